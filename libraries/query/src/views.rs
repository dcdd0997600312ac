//! Views of map objects in the recorded frames: choosing the frame that shows a candidate
//! best (most visible points, occlusion by other candidates penalised through a depth test),
//! drawing its red box, tiling views into a numbered grid, and the two VLM questions of the
//! paper (presence inside the box; which view shows a side of the object).

use super::chat::{ChatClient, ImagePart, ReplyKind};
use super::map_view::Candidate;
use super::model::Side;
use super::resolver::Check;
use core3d_api::{CameraView, MapObject, ObjectMap};
use image::{Rgb, RgbImage};
use nalgebra::{Matrix4, Point3};
use serde::Serialize;

/// Depth slack (m) before a point counts as hidden behind another candidate.
const OCCLUSION_SLACK_M: f32 = 0.05;
/// The depth buffer is kept at this fraction of the frame resolution.
const ZBUFFER_SCALE: f32 = 0.25;

/// Where an object's visible points fall in one frame.
#[derive(Clone, Debug, PartialEq)]
pub struct Visibility {
    pub camera: usize,
    pub visible: usize,
    /// Pixel box of the visible points: x0, y0, x1, y1.
    pub bbox: [u32; 4],
}

fn world_to_camera(camera: &CameraView) -> Option<Matrix4<f64>> {
    Matrix4::from_row_slice(&camera.camera_to_world).try_inverse()
}

/// Pixel and depth of each point of `object` in `camera` (points behind it or outside the
/// image are skipped).
fn project(
    object: &MapObject,
    camera: &CameraView,
    world_to_camera: &Matrix4<f64>,
) -> Vec<(f32, f32, f32)> {
    object
        .points
        .0
        .chunks_exact(3)
        .filter_map(|p| {
            let c = world_to_camera.transform_point(&Point3::new(
                p[0] as f64,
                p[1] as f64,
                p[2] as f64,
            ));
            let (u, v) = camera.intrinsics.project(&c.coords)?;
            let inside =
                u >= 0.0 && v >= 0.0 && u < camera.width as f64 && v < camera.height as f64;
            inside.then_some((u as f32, v as f32, c.z as f32))
        })
        .collect()
}

/// For each camera, how much of `target` is visible when `others` may hide it.
pub fn visibility(map: &ObjectMap, target: &MapObject, others: &[&MapObject]) -> Vec<Visibility> {
    map.cameras
        .iter()
        .enumerate()
        .filter_map(|(index, camera)| {
            let transform = world_to_camera(camera)?;
            let width = ((camera.width as f32 * ZBUFFER_SCALE).ceil() as usize).max(1);
            let height = ((camera.height as f32 * ZBUFFER_SCALE).ceil() as usize).max(1);
            let mut zbuffer = vec![f32::INFINITY; width * height];
            let cell = |u: f32, v: f32| {
                let x = ((u * ZBUFFER_SCALE) as usize).min(width - 1);
                let y = ((v * ZBUFFER_SCALE) as usize).min(height - 1);
                y * width + x
            };
            for other in others.iter().filter(|o| o.id != target.id) {
                for (u, v, z) in project(other, camera, &transform) {
                    let slot = &mut zbuffer[cell(u, v)];
                    *slot = slot.min(z);
                }
            }
            let mut visible = 0;
            let mut bbox = [u32::MAX, u32::MAX, 0, 0];
            for (u, v, z) in project(target, camera, &transform) {
                if z <= zbuffer[cell(u, v)] + OCCLUSION_SLACK_M {
                    visible += 1;
                    bbox[0] = bbox[0].min(u as u32);
                    bbox[1] = bbox[1].min(v as u32);
                    bbox[2] = bbox[2].max(u as u32 + 1);
                    bbox[3] = bbox[3].max(v as u32 + 1);
                }
            }
            (visible > 0).then_some(Visibility {
                camera: index,
                visible,
                bbox,
            })
        })
        .collect()
}

/// The frame that shows `target` best.
pub fn best_view(map: &ObjectMap, target: &MapObject, others: &[&MapObject]) -> Option<Visibility> {
    visibility(map, target, others)
        .into_iter()
        .max_by(|a, b| a.visible.cmp(&b.visible).then(b.camera.cmp(&a.camera)))
}

/// Draws a rectangle outline of `thickness` pixels.
pub fn draw_box(image: &mut RgbImage, bbox: [u32; 4], color: Rgb<u8>, thickness: u32) {
    let (width, height) = image.dimensions();
    let [x0, y0, x1, y1] = [
        bbox[0].min(width - 1),
        bbox[1].min(height - 1),
        bbox[2].min(width),
        bbox[3].min(height),
    ];
    for t in 0..thickness {
        for x in x0..x1 {
            for y in [y0 + t, y1.saturating_sub(1 + t)] {
                if y < height {
                    image.put_pixel(x, y, color);
                }
            }
        }
        for y in y0..y1 {
            for x in [x0 + t, x1.saturating_sub(1 + t)] {
                if x < width {
                    image.put_pixel(x, y, color);
                }
            }
        }
    }
}

fn encode_png(image: &RgbImage) -> Result<Vec<u8>, String> {
    let mut bytes = std::io::Cursor::new(Vec::new());
    image
        .write_to(&mut bytes, image::ImageFormat::Png)
        .map_err(|e| e.to_string())?;
    Ok(bytes.into_inner())
}

fn load_view(camera: &CameraView) -> Result<RgbImage, String> {
    let image = image::open(&camera.source)
        .map_err(|e| format!("cannot open view {}: {e}", camera.source))?
        .to_rgb8();
    if image.dimensions() == (camera.width, camera.height) {
        Ok(image)
    } else {
        Ok(image::imageops::resize(
            &image,
            camera.width,
            camera.height,
            image::imageops::Triangle,
        ))
    }
}

/// The frame with the candidate's red box, as PNG.
pub fn annotated_view(map: &ObjectMap, view: &Visibility) -> Result<Vec<u8>, String> {
    let mut image = load_view(&map.cameras[view.camera])?;
    draw_box(&mut image, view.bbox, Rgb([255, 0, 0]), 3);
    encode_png(&image)
}

/// The presence prompt of the paper.
pub fn presence_prompt(name: &str) -> String {
    format!(
        "Focus only on the red bounding box in the image. Ignore everything outside the box. Determine if the object {name} is present inside the box. It is valid even if only part of the object appears, as long as the main subject is included. Answer strictly with 'Yes' or 'No'."
    )
}

/// `Some(true)` for yes, `Some(false)` for no, `None` for anything else.
pub fn read_yes_no(reply: &str) -> Option<bool> {
    let word: String = reply
        .trim()
        .trim_matches(|c: char| !c.is_alphanumeric())
        .to_lowercase();
    match word.as_str() {
        "yes" => Some(true),
        "no" => Some(false),
        _ => None,
    }
}

/// What the presence check found for one candidate.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Verdict {
    Yes,
    No,
    /// A reply that is neither yes nor no.
    Unclear,
    /// No recorded frame shows the candidate, so nothing was asked.
    NoView,
    /// The request failed (transport, HTTP status, the frame's image).
    Failed,
}

impl Verdict {
    pub fn of_reply(reply: &str) -> Self {
        match read_yes_no(reply) {
            Some(true) => Verdict::Yes,
            Some(false) => Verdict::No,
            None => Verdict::Unclear,
        }
    }

    /// Yes or no: the VLM said something about the object.
    pub fn is_decided(self) -> bool {
        matches!(self, Verdict::Yes | Verdict::No)
    }
}

/// The rule for one name's checks: a `No` drops its candidate; a `Yes` keeps it; an undecided
/// candidate (unclear reply, no view, failed request) is kept only when no candidate of the
/// name passed. The paper retains "only candidates passing this check"; when one passes, that
/// is exactly what happens. When none passes, the undecided are what the paper would have had
/// without the check: the VLM gave no evidence against them, and dropping them would leave
/// the name without candidates (on a box-only map, always).
pub fn settle(checks: &mut [Check]) {
    let any_passed = checks.iter().any(|c| c.verdict == Verdict::Yes);
    for check in checks {
        check.kept = match check.verdict {
            Verdict::Yes => true,
            Verdict::No => false,
            Verdict::Unclear | Verdict::NoView | Verdict::Failed => !any_passed,
        };
    }
}

/// Asks the VLM whether each live candidate of `name` shows `description` (its name with its
/// attributes) in the candidate's best view, where `occluders` (every live candidate of the
/// query) may hide it; the checks come back settled by [`settle`].
pub fn verify(
    client: &ChatClient,
    map: &ObjectMap,
    name: &str,
    description: &str,
    candidates: &[Candidate],
    occluders: &[&MapObject],
) -> Vec<Check> {
    let live = candidates
        .iter()
        .filter(|c| c.dropped.is_none())
        .filter_map(|c| map.objects.iter().find(|o| o.id == c.id));
    let mut checks: Vec<Check> = live
        .map(|object| {
            let (frame, verdict, answer) = check_one(client, map, description, object, occluders);
            Check {
                id: object.id,
                name: name.to_string(),
                frame,
                verdict,
                answer,
                kept: true,
            }
        })
        .collect();
    settle(&mut checks);
    checks
}

/// The frame asked about, the verdict and the reply (or why there is none) for `object`.
fn check_one(
    client: &ChatClient,
    map: &ObjectMap,
    description: &str,
    object: &MapObject,
    occluders: &[&MapObject],
) -> (Option<u64>, Verdict, String) {
    let Some(view) = best_view(map, object, occluders) else {
        return (None, Verdict::NoView, "no view shows it".into());
    };
    let frame = Some(map.cameras[view.camera].frame_index);
    let reply = annotated_view(map, &view).and_then(|png| {
        client
            .ask(
                &presence_prompt(description),
                &[ImagePart { png }],
                ReplyKind::YesNo,
            )
            .map_err(|e| e.to_string())
    });
    match reply {
        Ok(reply) => (frame, Verdict::of_reply(&reply), reply.trim().to_string()),
        Err(problem) => {
            tracing::warn!("VLM check of object {} failed: {problem}", object.id);
            (frame, Verdict::Failed, format!("error: {problem}"))
        }
    }
}

const DIGITS: [[u8; 5]; 10] = [
    [0b111, 0b101, 0b101, 0b101, 0b111],
    [0b010, 0b110, 0b010, 0b010, 0b111],
    [0b111, 0b001, 0b111, 0b100, 0b111],
    [0b111, 0b001, 0b111, 0b001, 0b111],
    [0b101, 0b101, 0b111, 0b001, 0b001],
    [0b111, 0b100, 0b111, 0b001, 0b111],
    [0b111, 0b100, 0b111, 0b101, 0b111],
    [0b111, 0b001, 0b010, 0b010, 0b010],
    [0b111, 0b101, 0b111, 0b101, 0b111],
    [0b111, 0b101, 0b111, 0b001, 0b111],
];

fn draw_number(image: &mut RgbImage, number: usize, x: u32, y: u32, scale: u32) {
    for (position, digit) in number.to_string().bytes().enumerate() {
        let glyph = DIGITS[(digit - b'0') as usize];
        for (row, bits) in glyph.iter().enumerate() {
            for column in 0..3 {
                if bits & (0b100 >> column) != 0 {
                    for dy in 0..scale {
                        for dx in 0..scale {
                            let px = x + (position as u32 * 4 + column) * scale + dx;
                            let py = y + row as u32 * scale + dy;
                            if px < image.width() && py < image.height() {
                                image.put_pixel(px, py, Rgb([255, 255, 255]));
                            }
                        }
                    }
                }
            }
        }
    }
}

/// Tiles `views` (already annotated) into a grid of numbered, blue-bordered cells.
pub fn tile_grid(views: &[RgbImage], cell_width: u32, cell_height: u32) -> RgbImage {
    let columns = (views.len() as f32).sqrt().ceil().max(1.0) as u32;
    let rows = (views.len() as u32).div_ceil(columns).max(1);
    let label = 28;
    let mut grid = RgbImage::from_pixel(
        columns * cell_width,
        rows * (cell_height + label),
        Rgb([0, 0, 0]),
    );
    for (index, view) in views.iter().enumerate() {
        let (column, row) = (index as u32 % columns, index as u32 / columns);
        let (x, y) = (column * cell_width, row * (cell_height + label));
        let resized =
            image::imageops::resize(view, cell_width, cell_height, image::imageops::Triangle);
        image::imageops::overlay(&mut grid, &resized, x as i64, (y + label) as i64);
        draw_box(
            &mut grid,
            [x, y, x + cell_width, y + label + cell_height],
            Rgb([0, 0, 255]),
            3,
        );
        draw_number(&mut grid, index, x + cell_width / 2 - 6, y + 4, 4);
    }
    grid
}

/// The viewpoint prompt of the paper.
pub fn viewpoint_prompt(name: &str, side: Side) -> String {
    let side = match side {
        Side::Front => "front",
        Side::Back => "back",
        Side::Left => "left",
        Side::Right => "right",
    };
    format!(
        "In the provided image, multiple sub-images are arranged in a grid, each bordered in blue and labeled with a number at the top. In every sub-image, the target object '{name}' is indicated with a red bounding box. Ignore all other content. Determine which sub-image shows the object from the '{side}' view. Output only the index number above that sub-image."
    )
}

/// Yaw (degrees) of the direction from the object to the camera that shows its `side`:
/// views at 90-degree yaw bins around the object, centred on the room's axes (the walls run
/// at `room_yaw_deg`), tiled and numbered, and the VLM's pick.
pub fn ground_orientation(
    client: &ChatClient,
    map: &ObjectMap,
    anchor: &super::map_view::SceneObject,
    side: Side,
    room_yaw_deg: f32,
) -> Result<f32, String> {
    let object = map
        .objects
        .iter()
        .find(|o| o.id == anchor.id)
        .ok_or("the anchor is not in the map")?;
    let mut best_per_bin: [Option<(Visibility, f32)>; 4] = [None, None, None, None];
    for view in visibility(map, object, &[]) {
        let camera = &map.cameras[view.camera];
        let position = [
            camera.camera_to_world[3] as f32,
            camera.camera_to_world[7] as f32,
        ];
        let yaw = (position[1] - anchor.centroid[1])
            .atan2(position[0] - anchor.centroid[0])
            .to_degrees();
        let bin = yaw_bin(yaw, room_yaw_deg);
        let better = best_per_bin[bin]
            .as_ref()
            .is_none_or(|(v, _)| view.visible > v.visible);
        if better {
            best_per_bin[bin] = Some((view, room_yaw_deg + bin as f32 * 90.0));
        }
    }
    let chosen: Vec<(Visibility, f32)> = best_per_bin.into_iter().flatten().collect();
    if chosen.len() < 2 {
        return Err(format!(
            "only {} distinct viewpoint(s) of the object",
            chosen.len()
        ));
    }
    let mut images = Vec::new();
    for (view, _) in &chosen {
        let mut image = load_view(&map.cameras[view.camera])?;
        draw_box(&mut image, view.bbox, Rgb([255, 0, 0]), 3);
        images.push(image);
    }
    let grid = tile_grid(&images, 320, 240);
    let png = encode_png(&grid)?;
    let name = anchor.label.as_deref().unwrap_or("object");
    let reply = client
        .ask(
            &viewpoint_prompt(name, side),
            &[ImagePart { png }],
            ReplyKind::Index,
        )
        .map_err(|e| e.to_string())?;
    let index = super::llm::read_index_reply(&reply, chosen.len())?;
    Ok(chosen[index].1)
}

/// Which of the four 90-degree bins centred on `room_yaw_deg + k * 90` holds `yaw_deg`.
pub fn yaw_bin(yaw_deg: f32, room_yaw_deg: f32) -> usize {
    let relative = (yaw_deg - room_yaw_deg).rem_euclid(360.0);
    (((relative + 45.0) / 90.0) as usize) % 4
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn yaw_bins_are_centred_on_the_room_axes() {
        assert_eq!(yaw_bin(0.0, 0.0), 0);
        assert_eq!(yaw_bin(44.0, 0.0), 0);
        assert_eq!(yaw_bin(46.0, 0.0), 1);
        assert_eq!(yaw_bin(-46.0, 0.0), 3);
        // Walls at 30 degrees: a camera at yaw 70 looks along the room's first axis (30 + 40
        // is within 45 of 30), one at 80 is in the next bin, centred on 120.
        assert_eq!(yaw_bin(70.0, 30.0), 0);
        assert_eq!(yaw_bin(80.0, 30.0), 1);
        assert_eq!(yaw_bin(-20.0, 30.0), 3);
        assert_eq!(yaw_bin(200.0, 30.0), 2);
    }

    #[test]
    fn yes_and_no_are_read_strictly() {
        assert_eq!(read_yes_no("Yes"), Some(true));
        assert_eq!(read_yes_no(" no.\n"), Some(false));
        assert_eq!(read_yes_no("'No'"), Some(false));
        assert_eq!(read_yes_no("Probably yes"), None);
    }

    fn check(id: u32, verdict: Verdict) -> Check {
        Check {
            id,
            name: "chair".into(),
            frame: None,
            verdict,
            answer: String::new(),
            kept: false,
        }
    }

    fn kept(checks: &[Check]) -> Vec<bool> {
        checks.iter().map(|c| c.kept).collect()
    }

    #[test]
    fn undecided_candidates_stay_only_when_none_passed() {
        use Verdict::*;
        // One passed: only it stays.
        let mut checks: Vec<Check> = [Yes, No, Unclear, NoView, Failed]
            .into_iter()
            .enumerate()
            .map(|(id, v)| check(id as u32, v))
            .collect();
        settle(&mut checks);
        assert_eq!(kept(&checks), vec![true, false, false, false, false]);
        // None passed: the undecided stay, a No still goes.
        let mut checks: Vec<Check> = [No, Unclear, NoView, Failed]
            .into_iter()
            .enumerate()
            .map(|(id, v)| check(id as u32, v))
            .collect();
        settle(&mut checks);
        assert_eq!(kept(&checks), vec![false, true, true, true]);
        assert_eq!(Verdict::of_reply("Yes."), Yes);
        assert_eq!(Verdict::of_reply("I cannot tell"), Unclear);
    }

    #[test]
    fn boxes_and_grids_are_drawn() {
        let mut image = RgbImage::from_pixel(20, 10, Rgb([0, 0, 0]));
        draw_box(&mut image, [2, 2, 8, 6], Rgb([255, 0, 0]), 1);
        assert_eq!(*image.get_pixel(2, 2), Rgb([255, 0, 0]));
        assert_eq!(*image.get_pixel(7, 5), Rgb([255, 0, 0]));
        assert_eq!(*image.get_pixel(4, 4), Rgb([0, 0, 0]));
        let grid = tile_grid(&[image.clone(), image.clone(), image], 40, 20);
        // Three views tile as 2 columns x 2 rows of 40 x (20 + 28).
        assert_eq!(grid.dimensions(), (80, 96));
        assert_eq!(*grid.get_pixel(0, 0), Rgb([0, 0, 255]));
    }
}
