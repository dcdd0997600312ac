//! A ray caster over axis-aligned boxes: exact depth, colour with Lambert shading and a
//! procedural texture, and instance and class labels per pixel.

use super::room::{Part, Room};

/// Pinhole camera with OpenCV axes; `camera_to_world` is row-major 4x4.
#[derive(Clone, Debug)]
pub struct Camera {
    pub width: u32,
    pub height: u32,
    pub fx: f64,
    pub fy: f64,
    pub cx: f64,
    pub cy: f64,
    pub camera_to_world: [f64; 16],
}

/// One rendered frame.
pub struct Render {
    pub depth_m: Vec<f32>,
    pub rgb: Vec<u8>,
    /// Instance id + 1 per pixel (0: nothing hit).
    pub instance: Vec<u16>,
    /// Class id per pixel (0: nothing hit).
    pub class: Vec<u16>,
}

/// The nearest hit of a ray with a box: distance along the ray and the hit face's axis.
fn hit(origin: [f64; 3], direction: [f64; 3], part: &Part) -> Option<(f64, usize)> {
    let mut near = f64::NEG_INFINITY;
    let mut far = f64::INFINITY;
    let mut axis_hit = 0;
    for axis in 0..3 {
        let (low, high) = (part.min[axis] as f64, part.max[axis] as f64);
        if direction[axis].abs() < 1e-12 {
            if origin[axis] < low || origin[axis] > high {
                return None;
            }
            continue;
        }
        let (mut t0, mut t1) = (
            (low - origin[axis]) / direction[axis],
            (high - origin[axis]) / direction[axis],
        );
        if t0 > t1 {
            std::mem::swap(&mut t0, &mut t1);
        }
        if t0 > near {
            near = t0;
            axis_hit = axis;
        }
        far = far.min(t1);
        if near > far {
            return None;
        }
    }
    (near > 1e-6).then_some((near, axis_hit))
}

fn texture(part: &Part, point: [f64; 3], axis: usize) -> f32 {
    let (u, v) = match axis {
        0 => (point[1], point[2]),
        1 => (point[0], point[2]),
        _ => (point[0], point[1]),
    };
    match part.texture {
        1 => {
            if ((u / 0.15).floor() as i64 + (v / 0.15).floor() as i64) % 2 == 0 {
                1.0
            } else {
                0.85
            }
        }
        2 => {
            if (u / 0.08).floor() as i64 % 2 == 0 {
                1.0
            } else {
                0.9
            }
        }
        _ => 1.0,
    }
}

/// Renders `room` from `camera`.
pub fn render(room: &Room, camera: &Camera) -> Render {
    let m = &camera.camera_to_world;
    let origin = [m[3], m[7], m[11]];
    let light = [0.4f64, 0.3, 0.866];
    let pixels = (camera.width * camera.height) as usize;
    let mut out = Render {
        depth_m: vec![0.0; pixels],
        rgb: vec![0; pixels * 3],
        instance: vec![0; pixels],
        class: vec![0; pixels],
    };
    for v in 0..camera.height {
        for u in 0..camera.width {
            let ray_camera = [
                (u as f64 - camera.cx) / camera.fx,
                (v as f64 - camera.cy) / camera.fy,
                1.0,
            ];
            let direction = [
                m[0] * ray_camera[0] + m[1] * ray_camera[1] + m[2] * ray_camera[2],
                m[4] * ray_camera[0] + m[5] * ray_camera[1] + m[6] * ray_camera[2],
                m[8] * ray_camera[0] + m[9] * ray_camera[1] + m[10] * ray_camera[2],
            ];
            let mut best: Option<(f64, usize, &Part)> = None;
            for part in &room.parts {
                if let Some((t, axis)) = hit(origin, direction, part) {
                    if best.is_none_or(|(bt, _, _)| t < bt) {
                        best = Some((t, axis, part));
                    }
                }
            }
            let index = (v * camera.width + u) as usize;
            if let Some((t, axis, part)) = best {
                // The camera-frame ray has z = 1, so the ray parameter is the depth.
                out.depth_m[index] = t as f32;
                let point = [
                    origin[0] + t * direction[0],
                    origin[1] + t * direction[1],
                    origin[2] + t * direction[2],
                ];
                let shade = 0.55 + 0.45 * light[axis].abs() as f32;
                let brightness = shade * texture(part, point, axis);
                for c in 0..3 {
                    out.rgb[3 * index + c] = (part.color[c] * brightness * 255.0)
                        .round()
                        .clamp(0.0, 255.0) as u8;
                }
                out.instance[index] = part.instance as u16 + 1;
                out.class[index] = part.class as u16;
            }
        }
    }
    out
}

/// A camera at `position` looking at `target`, z up, OpenCV axes.
pub fn look_at(position: [f64; 3], target: [f64; 3], width: u32, height: u32, fx: f64) -> Camera {
    Camera {
        width,
        height,
        fx,
        fy: fx,
        cx: (width as f64 - 1.0) / 2.0,
        cy: (height as f64 - 1.0) / 2.0,
        camera_to_world: core3d_api::look_at(position, target),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn depth_of_a_wall_straight_ahead_is_exact() {
        let room = Room {
            width: 1.0,
            depth: 1.0,
            height: 1.0,
            parts: vec![Part {
                min: [3.0, -5.0, -5.0],
                max: [3.1, 5.0, 5.0],
                instance: 4,
                class: 2,
                color: [1.0, 0.5, 0.0],
                texture: 0,
            }],
            instances: Vec::new(),
        };
        // Camera at the origin looking along +x: the wall's face at x = 3 is 3 m away for
        // every pixel (depth is along the optical axis, not along the ray).
        let camera = look_at([0.0, 0.0, 0.0], [1.0, 0.0, 0.0], 9, 7, 5.0);
        let render = render(&room, &camera);
        assert!(
            render.depth_m.iter().all(|&d| (d - 3.0).abs() < 1e-5),
            "{:?}",
            &render.depth_m[..3]
        );
        assert!(render.instance.iter().all(|&i| i == 5));
        assert!(render.class.iter().all(|&c| c == 2));
        // Face x has normal weight light[0] = 0.4: shade 0.55 + 0.18 = 0.73; red 255 * 0.73.
        assert_eq!(render.rgb[0], 186);
    }
}
