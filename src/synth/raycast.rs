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

/// The brightness factor of procedural texture `texture` (0 plain, 1 checker, 2 stripes) at
/// `point` on a face across `axis`.
fn texture(texture: u8, point: [f64; 3], axis: usize) -> f32 {
    let (u, v) = match axis {
        0 => (point[1], point[2]),
        1 => (point[0], point[2]),
        _ => (point[0], point[1]),
    };
    match texture {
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

/// The direction of the light, for Lambert shading.
const LIGHT: [f64; 3] = [0.4, 0.3, 0.866];

/// What the nearest hit of a pixel's ray records.
struct Shaded {
    /// Distance along the ray: the depth, as the camera-frame ray has z = 1.
    t: f64,
    /// Shade times texture.
    brightness: f32,
    color: [f32; 3],
    instance: u32,
    class: u32,
}

/// Casts a ray from `camera`'s centre through every pixel and records what `nearest` makes
/// of it (given the ray's origin and direction in the world).
fn cast(camera: &Camera, nearest: impl Fn([f64; 3], [f64; 3]) -> Option<Shaded>) -> Render {
    let m = &camera.camera_to_world;
    let origin = [m[3], m[7], m[11]];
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
            let direction = [0, 4, 8].map(|r| {
                m[r] * ray_camera[0] + m[r + 1] * ray_camera[1] + m[r + 2] * ray_camera[2]
            });
            let index = (v * camera.width + u) as usize;
            if let Some(hit) = nearest(origin, direction) {
                out.depth_m[index] = hit.t as f32;
                for c in 0..3 {
                    out.rgb[3 * index + c] = (hit.color[c] * hit.brightness * 255.0)
                        .round()
                        .clamp(0.0, 255.0) as u8;
                }
                out.instance[index] = hit.instance as u16 + 1;
                out.class[index] = hit.class as u16;
            }
        }
    }
    out
}

/// Renders `room` from `camera`.
pub fn render(room: &Room, camera: &Camera) -> Render {
    cast(camera, |origin, direction| {
        let mut best: Option<(f64, usize, &Part)> = None;
        for part in &room.parts {
            if let Some((t, axis)) = hit(origin, direction, part) {
                if best.is_none_or(|(bt, _, _)| t < bt) {
                    best = Some((t, axis, part));
                }
            }
        }
        let (t, axis, part) = best?;
        let point = [
            origin[0] + t * direction[0],
            origin[1] + t * direction[1],
            origin[2] + t * direction[2],
        ];
        let shade = 0.55 + 0.45 * LIGHT[axis].abs() as f32;
        Some(Shaded {
            t,
            brightness: shade * texture(part.texture, point, axis),
            color: part.color,
            instance: part.instance,
            class: part.class,
        })
    })
}

/// A box turned about the vertical axis, with what a pixel that sees it records.
#[derive(Clone, Debug)]
pub struct OrientedPart {
    pub obb: super::obb::Obb,
    pub instance: u32,
    pub class: u32,
    pub color: [f32; 3],
    pub texture: u8,
}

/// Distance, world normal, hit point in the box's frame, face axis.
type OrientedHit = (f64, [f64; 3], [f64; 3], usize);

/// The nearest hit of a ray with an oriented box: distance, the hit face's normal in the
/// world, and the hit point and face axis in the box's frame (for the texture). The ray is
/// turned into the box's frame, where the box is axis-aligned.
fn hit_oriented(origin: [f64; 3], direction: [f64; 3], part: &OrientedPart) -> Option<OrientedHit> {
    let b = &part.obb;
    let (s, c) = (b.yaw as f64).sin_cos();
    let to_local = |v: [f64; 2]| [v[0] * c + v[1] * s, -v[0] * s + v[1] * c];
    let o = to_local([
        origin[0] - b.centre[0] as f64,
        origin[1] - b.centre[1] as f64,
    ]);
    let d = to_local([direction[0], direction[1]]);
    let local = Part {
        min: [-b.half[0], -b.half[1], b.z[0]],
        max: [b.half[0], b.half[1], b.z[1]],
        instance: part.instance,
        class: part.class,
        color: part.color,
        texture: part.texture,
    };
    let (o3, d3) = ([o[0], o[1], origin[2]], [d[0], d[1], direction[2]]);
    let (t, axis) = hit(o3, d3, &local)?;
    let normal = match axis {
        0 => [c, s, 0.0],
        1 => [-s, c, 0.0],
        _ => [0.0, 0.0, 1.0],
    };
    let point = [o3[0] + t * d3[0], o3[1] + t * d3[1], o3[2] + t * d3[2]];
    Some((t, normal, point, axis))
}

/// Renders oriented `parts` from `camera`, as `render` does axis-aligned ones.
pub fn render_oriented(parts: &[OrientedPart], camera: &Camera) -> Render {
    cast(camera, |origin, direction| {
        let mut best: Option<(OrientedHit, &OrientedPart)> = None;
        for part in parts {
            if let Some(hit) = hit_oriented(origin, direction, part) {
                if best.as_ref().is_none_or(|b| hit.0 < b.0 .0) {
                    best = Some((hit, part));
                }
            }
        }
        let ((t, normal, point, axis), part) = best?;
        let lit = LIGHT[0] * normal[0] + LIGHT[1] * normal[1] + LIGHT[2] * normal[2];
        let shade = 0.55 + 0.45 * lit.abs() as f32;
        Some(Shaded {
            t,
            brightness: shade * texture(part.texture, point, axis),
            color: part.color,
            instance: part.instance,
            class: part.class,
        })
    })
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

    #[test]
    fn a_turned_box_is_hit_where_its_turned_face_is() {
        // A 2 x 2 x 2 box at (3, 0) turned 45 degrees: along +x from the origin the ray
        // meets its corner edge at x = 3 - sqrt 2 = 1.5858, and the face it enters has a
        // normal at 45 degrees (either of the two meeting there).
        let part = OrientedPart {
            obb: super::super::obb::Obb {
                centre: [3.0, 0.0],
                half: [1.0, 1.0],
                yaw: std::f32::consts::FRAC_PI_4,
                z: [-1.0, 1.0],
            },
            instance: 2,
            class: 1,
            color: [1.0, 1.0, 1.0],
            texture: 0,
        };
        let (t, normal, _, _) = hit_oriented([0.0, 0.0, 0.0], [1.0, 0.0, 0.0], &part).unwrap();
        assert!((t - (3.0 - 2f64.sqrt())).abs() < 1e-5, "{t}");
        assert!((normal[0].abs() - 0.5f64.sqrt()).abs() < 1e-5, "{normal:?}");
        let camera = look_at([0.0, 0.0, 0.0], [1.0, 0.0, 0.0], 9, 7, 5.0);
        let frame = render_oriented(&[part], &camera);
        let centre = (3 * 9 + 4) as usize;
        assert!((frame.depth_m[centre] - 1.5858).abs() < 1e-3);
        assert_eq!(frame.instance[centre], 3);
    }
}
