//! `core3d render MAP --out map.png [--labels]`: a picture of a map without a viewer. Two
//! panels side by side: an oblique view (from 45° around the vertical, 35° above the horizon)
//! and a top-down view, each an orthographic projection fitted to the map, points splatted
//! with a depth buffer and coloured by object (the Foxglove channels' colours), label text at
//! each object's centroid. The world's z axis is up.

mod font;

use anyhow::{Context, Result};
use core3d_api::ObjectMap;
use std::path::PathBuf;

/// The arguments of `core3d render`.
#[derive(clap::Args, Clone, Debug)]
pub struct RenderArgs {
    /// Map folder written by `run` (map.c3d), or the map.c3d file.
    pub map: PathBuf,
    /// The PNG to write.
    #[arg(long)]
    pub out: PathBuf,
    /// Write each object's label (or id) at its centroid.
    #[arg(long)]
    pub labels: bool,
    /// Width of each of the two panels, pixels.
    #[arg(long, default_value_t = 640)]
    pub width: u32,
}

impl RenderArgs {
    pub fn execute(&self) -> Result<()> {
        let map = core3d_operators::map_writer::read_map(&self.map)?;
        let image = render(&map, self.width.max(64), self.labels);
        image
            .save(&self.out)
            .with_context(|| format!("cannot write {}", self.out.display()))?;
        eprintln!(
            "{} objects drawn into {}",
            map.objects.len(),
            self.out.display()
        );
        Ok(())
    }
}

/// A view: world point -> (screen x, screen y, depth towards the viewer).
type Projection = fn([f32; 3]) -> [f32; 3];

fn oblique(p: [f32; 3]) -> [f32; 3] {
    let (sin_a, cos_a) = std::f32::consts::FRAC_PI_4.sin_cos();
    let (sin_e, cos_e) = 35f32.to_radians().sin_cos();
    let x = cos_a * p[0] - sin_a * p[1];
    let y = sin_a * p[0] + cos_a * p[1];
    // Screen up is world up tilted towards the viewer, who looks from -y rotated.
    [x, -(cos_e * p[2] + sin_e * y), cos_e * y - sin_e * p[2]]
}

fn top_down(p: [f32; 3]) -> [f32; 3] {
    [p[0], -p[1], -p[2]]
}

/// Both panels of `map`, each `panel_width` wide.
pub fn render(map: &ObjectMap, panel_width: u32, labels: bool) -> image::RgbImage {
    let height = panel_width * 3 / 4;
    let mut canvas = image::RgbImage::from_pixel(panel_width * 2, height, image::Rgb([24, 24, 28]));
    for (panel, projection) in [oblique as Projection, top_down].into_iter().enumerate() {
        draw_panel(
            &mut canvas,
            map,
            projection,
            panel as u32 * panel_width,
            panel_width,
            height,
            labels,
        );
    }
    canvas
}

fn draw_panel(
    canvas: &mut image::RgbImage,
    map: &ObjectMap,
    projection: Projection,
    x0: u32,
    width: u32,
    height: u32,
    labels: bool,
) {
    let projected: Vec<(usize, [f32; 3])> = map
        .objects
        .iter()
        .enumerate()
        .flat_map(|(index, object)| {
            object
                .points
                .0
                .chunks_exact(3)
                .map(move |p| (index, projection([p[0], p[1], p[2]])))
        })
        .collect();
    if projected.is_empty() {
        return;
    }
    let (mut min, mut max) = ([f32::MAX; 2], [f32::MIN; 2]);
    for (_, p) in &projected {
        for axis in 0..2 {
            min[axis] = min[axis].min(p[axis]);
            max[axis] = max[axis].max(p[axis]);
        }
    }
    let margin = 0.05;
    let scale = ((width as f32 * (1.0 - 2.0 * margin)) / (max[0] - min[0]).max(1e-6))
        .min((height as f32 * (1.0 - 2.0 * margin)) / (max[1] - min[1]).max(1e-6));
    let offset = [
        x0 as f32 + (width as f32 - scale * (max[0] - min[0])) / 2.0,
        (height as f32 - scale * (max[1] - min[1])) / 2.0,
    ];
    let to_pixel = |p: [f32; 3]| {
        (
            offset[0] + (p[0] - min[0]) * scale,
            offset[1] + (p[1] - min[1]) * scale,
        )
    };
    let mut depth = vec![f32::MAX; (width * height) as usize];
    let colors: Vec<[u8; 3]> = map
        .objects
        .iter()
        .map(|o| core3d_api::palette::object_color(o.id))
        .collect();
    for (index, p) in &projected {
        let (px, py) = to_pixel(*p);
        for (dx, dy) in [(0, 0), (1, 0), (0, 1), (1, 1)] {
            let (x, y) = (px as i64 + dx, py as i64 + dy);
            if x < x0 as i64 || x >= (x0 + width) as i64 || y < 0 || y >= height as i64 {
                continue;
            }
            let slot = &mut depth[(y as u32 * width + (x as u32 - x0)) as usize];
            if p[2] < *slot {
                *slot = p[2];
                canvas.put_pixel(x as u32, y as u32, image::Rgb(colors[*index]));
            }
        }
    }
    if labels {
        for object in &map.objects {
            let text = object
                .label
                .clone()
                .unwrap_or_else(|| object.id.to_string());
            let (px, py) = to_pixel(projection(object.centroid));
            draw_text(canvas, &text, px as i64, py as i64, x0, width);
        }
    }
}

/// White text with a dark outline, centred on (x, y), clipped to the panel.
fn draw_text(canvas: &mut image::RgbImage, text: &str, x: i64, y: i64, x0: u32, width: u32) {
    let advance = font::WIDTH as i64 + 1;
    let left = x - advance * text.chars().count() as i64 / 2;
    let top = y - font::HEIGHT as i64 / 2;
    for (pass, color) in [(0, [0, 0, 0]), (1, [255, 255, 255])] {
        for (i, c) in text.chars().enumerate() {
            let rows = font::glyph(c);
            for (row, bits) in rows.iter().enumerate() {
                for column in 0..font::WIDTH {
                    if bits & (1 << (font::WIDTH - 1 - column)) == 0 {
                        continue;
                    }
                    let gx = left + i as i64 * advance + column as i64;
                    let gy = top + row as i64;
                    let around: &[(i64, i64)] = if pass == 0 {
                        &[(-1, 0), (1, 0), (0, -1), (0, 1)]
                    } else {
                        &[(0, 0)]
                    };
                    for (dx, dy) in around {
                        let (px, py) = (gx + dx, gy + dy);
                        if px >= x0 as i64
                            && px < (x0 + width) as i64
                            && py >= 0
                            && py < canvas.height() as i64
                        {
                            canvas.put_pixel(px as u32, py as u32, image::Rgb(color));
                        }
                    }
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use core3d_api::{F32Array, MapObject};

    fn object(id: u32, points: Vec<f32>) -> MapObject {
        MapObject {
            id,
            points: F32Array(points),
            colors: Vec::new(),
            ..Default::default()
        }
    }

    #[test]
    fn top_down_puts_objects_where_they_are_in_their_colours() {
        // Two single-point objects at x = 0 and x = 1 (same y): in the top-down panel (the
        // right half) the first lands left of the second, each in its object's colour.
        let map = ObjectMap {
            voxel_size: 0.05,
            cameras: Vec::new(),
            objects: vec![
                object(0, vec![0.0, 0.0, 0.0]),
                object(1, vec![1.0, 0.0, 0.0]),
            ],
        };
        let image = render(&map, 100, false);
        assert_eq!((image.width(), image.height()), (200, 75));
        let find = |id: u32| {
            let color = image::Rgb(core3d_api::palette::object_color(id));
            (100..200)
                .flat_map(|x| (0..75).map(move |y| (x, y)))
                .find(|&(x, y)| *image.get_pixel(x, y) == color)
        };
        let (a, b) = (find(0).unwrap(), find(1).unwrap());
        // Fitted with a 5 % margin: x = 0 at 105, x = 1 at 195 (scale 90 px/m).
        assert_eq!(a, (105, 37));
        assert_eq!(b.0, 195);
        assert_eq!(a.1, b.1);
    }

    #[test]
    fn oblique_view_of_a_point_above_another_is_higher_on_screen() {
        let below = oblique([0.0, 0.0, 0.0]);
        let above = oblique([0.0, 0.0, 1.0]);
        assert!(above[1] < below[1]);
        assert!((above[0] - below[0]).abs() < 1e-6);
    }
}
