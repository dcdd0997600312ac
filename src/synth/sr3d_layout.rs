//! The Sr3D layout: a turned room with thick and missing wall pieces, furniture of oriented
//! boxes that does not all stand with its back to a wall, and a generated front for every
//! object that has one. Every distribution is in docs/sr3d-synth.md; keep the two in step.

use super::obb::{rotate, Obb};
use super::rng::Rng;

/// Class names of the layout; ids are positions + 1 (0 means nothing).
pub const SR3D_CLASSES: &[&str] = &[
    "wall",
    "floor",
    "ceiling",
    "bed",
    "nightstand",
    "pillow",
    "desk",
    "office chair",
    "chair",
    "table",
    "coffee table",
    "couch",
    "armchair",
    "cabinet",
    "bookshelf",
    "trash can",
    "box",
    "plant",
    "lamp",
];

pub fn sr3d_class_id(name: &str) -> u32 {
    super::class_id_in(SR3D_CLASSES, name)
}

/// One object in world coordinates.
#[derive(Clone, Debug)]
pub struct Object {
    pub id: u32,
    pub class: &'static str,
    pub parts: Vec<Obb>,
    /// The object's own oriented box: first axis across, second axis out of its front.
    pub footprint: Obb,
    /// Unit horizontal vector out of the front, for classes that have one.
    pub front: Option<[f32; 2]>,
    /// The object this one was placed against (a seat's table, a pillow's bed).
    pub parent: Option<u32>,
    pub color: [f32; 3],
    pub texture: u8,
}

impl Object {
    pub fn aabb(&self) -> ([f32; 3], [f32; 3]) {
        let mut min = [f32::INFINITY; 3];
        let mut max = [f32::NEG_INFINITY; 3];
        for part in &self.parts {
            let (lo, hi) = part.aabb();
            for k in 0..3 {
                min[k] = min[k].min(lo[k]);
                max[k] = max[k].max(hi[k]);
            }
        }
        (min, max)
    }
}

pub struct Sr3dRoom {
    pub width: f32,
    pub depth: f32,
    pub height: f32,
    /// The room's turn about the world origin, degrees in [-45, 45).
    pub yaw_deg: f32,
    pub objects: Vec<Object>,
}

impl Sr3dRoom {
    /// Whether a point lies inside the room's inner box (turned back into the room's frame).
    pub fn inside(&self, p: [f32; 3]) -> bool {
        let local = rotate([p[0], p[1]], -self.yaw_deg.to_radians());
        super::in_room_box(
            [local[0], local[1], p[2]],
            self.width,
            self.depth,
            self.height,
        )
    }
}

const HEIGHT: f32 = 2.7;
const TRIES: usize = 60;
const CLEARANCE: f32 = 0.1;
const MAX_WALL: f32 = 0.4;

/// A local part: x across `[0, w]`, y from the back (0) to the front (`d`), z up.
type Local = ([f32; 3], [f32; 3]);

struct Shape {
    parts: Vec<Local>,
    w: f32,
    d: f32,
}

fn legs(parts: &mut Vec<Local>, w: f32, d: f32, top: f32, leg: f32) {
    for (x, y) in [
        (0.0, 0.0),
        (w - leg, 0.0),
        (0.0, d - leg),
        (w - leg, d - leg),
    ] {
        parts.push(([x, y, 0.0], [x + leg, y + leg, top]));
    }
}

fn shape(class: &str, rng: &mut Rng) -> Shape {
    let s = rng.range(0.9, 1.1);
    let (parts, w, d) = match class {
        "bed" => {
            let (w, d) = (1.6 * s, 2.0 * s);
            let parts = vec![
                ([0.0, 0.0, 0.0], [w, d, 0.5]),
                ([0.0, 0.0, 0.5], [w, 0.08, 1.0]),
            ];
            (parts, w, d)
        }
        "nightstand" => (
            vec![([0.0; 3], [0.45 * s, 0.4 * s, 0.55])],
            0.45 * s,
            0.4 * s,
        ),
        "pillow" => (vec![([0.0; 3], [0.5, 0.35, 0.14])], 0.5, 0.35),
        "desk" => {
            let (w, d) = (1.2 * s, 0.6 * s);
            let parts = vec![
                ([0.0, 0.0, 0.72], [w, d, 0.75]),
                ([0.0, 0.0, 0.0], [0.04, d, 0.72]),
                ([w - 0.04, 0.0, 0.0], [w, d, 0.72]),
                ([0.04, 0.0, 0.3], [w - 0.04, 0.03, 0.72]),
            ];
            (parts, w, d)
        }
        "office chair" => {
            let w = 0.5 * s;
            let c = w / 2.0;
            let parts = vec![
                ([0.05, 0.05, 0.0], [w - 0.05, w - 0.05, 0.06]),
                ([c - 0.03, c - 0.03, 0.06], [c + 0.03, c + 0.03, 0.4]),
                ([0.0, 0.0, 0.4], [w, w, 0.48]),
                ([0.0, 0.0, 0.48], [w, 0.06, 0.95]),
            ];
            (parts, w, w)
        }
        "chair" => {
            let w = 0.45 * s;
            let parts = vec![([0.0; 3], [w, w, 0.45]), ([0.0, 0.0, 0.45], [w, 0.06, 0.9])];
            (parts, w, w)
        }
        "table" => {
            let (w, d) = (1.3 * s, 0.8 * s);
            let mut parts = vec![([0.0, 0.0, 0.7], [w, d, 0.75])];
            legs(&mut parts, w, d, 0.7, 0.06);
            (parts, w, d)
        }
        "coffee table" => {
            let (w, d) = (0.9, 0.5);
            let mut parts = vec![([0.0, 0.0, 0.4], [w, d, 0.45])];
            legs(&mut parts, w, d, 0.4, 0.05);
            (parts, w, d)
        }
        "couch" => {
            let (w, d) = (2.0 * s, 0.9 * s);
            let parts = vec![
                ([0.0; 3], [w, d, 0.42]),
                ([0.0, 0.0, 0.42], [w, 0.2, 0.85]),
                ([0.0, 0.2, 0.42], [0.15, d, 0.6]),
                ([w - 0.15, 0.2, 0.42], [w, d, 0.6]),
            ];
            (parts, w, d)
        }
        "armchair" => {
            let w = 0.8 * s;
            let parts = vec![
                ([0.0; 3], [w, w, 0.42]),
                ([0.0, 0.0, 0.42], [w, 0.18, 0.85]),
                ([0.0, 0.18, 0.42], [0.14, w, 0.62]),
                ([w - 0.14, 0.18, 0.42], [w, w, 0.62]),
            ];
            (parts, w, w)
        }
        "cabinet" => (vec![([0.0; 3], [0.8 * s, 0.45, 1.8 * s])], 0.8 * s, 0.45),
        "bookshelf" => {
            let (w, d, h) = (1.0 * s, 0.35, 2.0);
            let mut parts = vec![([0.0; 3], [w, 0.03, h])];
            for side in [0.0, w - 0.03] {
                parts.push(([side, 0.03, 0.0], [side + 0.03, d, h]));
            }
            for shelf in 0..5 {
                let z = shelf as f32 * 0.48;
                parts.push(([0.03, 0.03, z], [w - 0.03, d, z + 0.03]));
            }
            (parts, w, d)
        }
        "trash can" => (vec![([0.0; 3], [0.32, 0.32, 0.42])], 0.32, 0.32),
        "box" => {
            let (w, d, h) = (
                rng.range(0.3, 0.45),
                rng.range(0.3, 0.45),
                rng.range(0.2, 0.35),
            );
            (vec![([0.0; 3], [w, d, h])], w, d)
        }
        "plant" => {
            let parts = vec![
                ([0.05, 0.05, 0.0], [0.3, 0.3, 0.3]),
                ([0.0, 0.0, 0.3], [0.35, 0.35, 0.8]),
            ];
            (parts, 0.35, 0.35)
        }
        "lamp" => {
            let parts = vec![
                ([0.1, 0.1, 0.0], [0.2, 0.2, 1.3]),
                ([0.0, 0.0, 1.3], [0.3, 0.3, 1.55]),
            ];
            (parts, 0.3, 0.3)
        }
        _ => (vec![([0.0; 3], [0.4, 0.4, 0.4])], 0.4, 0.4),
    };
    Shape { parts, w, d }
}

fn has_front(class: &str) -> bool {
    matches!(
        class,
        "bed"
            | "nightstand"
            | "desk"
            | "office chair"
            | "chair"
            | "armchair"
            | "couch"
            | "cabinet"
            | "bookshelf"
    )
}

fn class_color(class: &str, rng: &mut Rng) -> [f32; 3] {
    let base: [f32; 3] = match class {
        "wall" => [0.85, 0.83, 0.78],
        "floor" => [0.55, 0.42, 0.3],
        "ceiling" => [0.95, 0.95, 0.95],
        "bed" => [0.3, 0.4, 0.7],
        "pillow" => [0.95, 0.9, 0.8],
        "couch" | "armchair" => [0.6, 0.2, 0.2],
        "table" | "coffee table" | "desk" | "nightstand" | "bookshelf" => [0.6, 0.45, 0.25],
        "chair" | "office chair" => [0.2, 0.5, 0.3],
        "cabinet" => [0.75, 0.75, 0.7],
        "lamp" => [0.9, 0.85, 0.5],
        "plant" => [0.2, 0.6, 0.2],
        "trash can" => [0.3, 0.3, 0.35],
        "box" => [0.7, 0.55, 0.35],
        _ => [0.5, 0.5, 0.5],
    };
    base.map(|v| (v + rng.range(-0.08, 0.08)).clamp(0.05, 1.0))
}

/// Where an object stands: the centre of its footprint, the direction out of its front and
/// the height of its base.
#[derive(Clone, Copy)]
struct Pose {
    centre: [f32; 2],
    front: [f32; 2],
    base: f32,
}

fn placed(shape: &Shape, pose: Pose) -> (Vec<Obb>, Obb) {
    let f = pose.front;
    let across = [f[1], -f[0]];
    let yaw = across[1].atan2(across[0]);
    let at = |u: f32, v: f32| {
        [
            pose.centre[0] + u * across[0] + v * f[0],
            pose.centre[1] + u * across[1] + v * f[1],
        ]
    };
    let parts = shape
        .parts
        .iter()
        .map(|(lo, hi)| Obb {
            centre: at(
                (lo[0] + hi[0]) / 2.0 - shape.w / 2.0,
                (lo[1] + hi[1]) / 2.0 - shape.d / 2.0,
            ),
            half: [(hi[0] - lo[0]) / 2.0, (hi[1] - lo[1]) / 2.0],
            yaw,
            z: [pose.base + lo[2], pose.base + hi[2]],
        })
        .collect();
    let top = shape.parts.iter().fold(0.0f32, |t, (_, hi)| t.max(hi[2]));
    let footprint = Obb {
        centre: pose.centre,
        half: [shape.w / 2.0, shape.d / 2.0],
        yaw,
        z: [pose.base, pose.base + top],
    };
    (parts, footprint)
}

/// A wall: its start corner, the direction along it, the direction into the room, its length.
fn wall(k: usize, width: f32, depth: f32) -> ([f32; 2], [f32; 2], [f32; 2], f32) {
    match k {
        0 => ([0.0, 0.0], [0.0, 1.0], [1.0, 0.0], depth),
        1 => ([width, 0.0], [0.0, 1.0], [-1.0, 0.0], depth),
        2 => ([0.0, 0.0], [1.0, 0.0], [0.0, 1.0], width),
        _ => ([0.0, depth], [1.0, 0.0], [0.0, -1.0], width),
    }
}

fn add(p: [f32; 2], v: [f32; 2], k: f32) -> [f32; 2] {
    [p[0] + k * v[0], p[1] + k * v[1]]
}

struct Builder {
    width: f32,
    depth: f32,
    objects: Vec<Object>,
    rng: Rng,
}

impl Builder {
    fn push(&mut self, class: &'static str, parts: Vec<Obb>, footprint: Obb, front: bool) -> u32 {
        let id = self.objects.len() as u32;
        let color = class_color(class, &mut self.rng);
        let texture = self.rng.below(3) as u8;
        let front = front.then(|| footprint.axes()[1]);
        self.objects.push(Object {
            id,
            class,
            parts,
            footprint,
            front,
            parent: None,
            color,
            texture,
        });
        id
    }

    fn inside(&self, footprint: &Obb) -> bool {
        let e = 0.01;
        footprint
            .corners()
            .iter()
            .all(|c| c[0] >= -e && c[0] <= self.width + e && c[1] >= -e && c[1] <= self.depth + e)
    }

    fn free(&self, footprint: &Obb, parent: Option<u32>) -> bool {
        self.objects.iter().all(|o| {
            matches!(o.class, "wall" | "floor" | "ceiling")
                || Some(o.id) == parent
                || !o.footprint.overlaps(footprint, CLEARANCE)
        })
    }

    /// Places `class` at the first pose `pose` draws that fits, up to `TRIES` times.
    fn place(
        &mut self,
        class: &'static str,
        parent: Option<u32>,
        mut pose: impl FnMut(&mut Rng, &Shape, &Builder) -> Pose,
    ) -> Option<u32> {
        let shape = shape(class, &mut self.rng);
        for _ in 0..TRIES {
            let mut rng = Rng::new(self.rng.next_u64());
            let p = pose(&mut rng, &shape, self);
            let (parts, footprint) = placed(&shape, p);
            if self.inside(&footprint) && (p.base > 0.0 || self.free(&footprint, parent)) {
                let id = self.push(class, parts, footprint, has_front(class));
                self.objects[id as usize].parent = parent;
                return Some(id);
            }
        }
        None
    }

    fn anywhere(&self, rng: &mut Rng, shape: &Shape) -> [f32; 2] {
        let r = 0.5 * shape.w.hypot(shape.d);
        [
            rng.range(r, (self.width - r).max(r)),
            rng.range(r, (self.depth - r).max(r)),
        ]
    }

    /// A pose with the back against wall `k` (at `gap` from it), at a uniform place along it.
    fn against(&self, rng: &mut Rng, shape: &Shape, k: usize, gap: f32) -> Pose {
        let (start, along, inward, length) = wall(k, self.width, self.depth);
        let position = rng.range(shape.w / 2.0, (length - shape.w / 2.0).max(shape.w / 2.0));
        let centre = add(add(start, along, position), inward, gap + shape.d / 2.0);
        Pose {
            centre,
            front: inward,
            base: 0.0,
        }
    }

    fn against_any(&self, rng: &mut Rng, shape: &Shape) -> Pose {
        let k = rng.below(4);
        let gap = rng.range(0.0, 0.05);
        self.against(rng, shape, k, gap)
    }
}

fn turned(v: [f32; 2], degrees: f32) -> [f32; 2] {
    rotate(v, degrees.to_radians())
}

fn walls(b: &mut Builder) {
    let (width, depth) = (b.width, b.depth);
    for k in 0..4 {
        let (start, along, inward, length) = wall(k, width, depth);
        let pieces = 1 + b.rng.below(3);
        let mut cuts: Vec<f32> = (1..pieces)
            .map(|_| b.rng.range(0.6, (length - 0.6).max(0.6)))
            .collect();
        cuts.sort_by(f32::total_cmp);
        let mut edges = vec![0.0f32];
        for cut in cuts {
            if cut - edges[edges.len() - 1] >= 0.6 && length - cut >= 0.6 {
                edges.push(cut);
            }
        }
        edges.push(length);
        // The walls along x close the corners over the thickest wall there can be.
        if k >= 2 {
            edges[0] = -MAX_WALL;
            let last = edges.len() - 1;
            edges[last] = length + MAX_WALL;
        }
        let count = edges.len() - 1;
        let mut hole = false;
        for i in 0..count {
            let thickness = b.rng.range(0.06, MAX_WALL);
            let missing = b.rng.unit() < 0.2;
            if missing && !hole && count > 1 {
                hole = true;
                continue;
            }
            let (a, c) = (edges[i], edges[i + 1]);
            let centre = add(add(start, along, (a + c) / 2.0), inward, -thickness / 2.0);
            let piece = Obb {
                centre,
                half: [(c - a) / 2.0, thickness / 2.0],
                yaw: along[1].atan2(along[0]),
                z: [0.0, HEIGHT],
            };
            b.push("wall", vec![piece], piece, false);
        }
    }
    for (class, z) in [("floor", [-0.1, 0.0]), ("ceiling", [HEIGHT, HEIGHT + 0.1])] {
        let slab = Obb {
            centre: [width / 2.0, depth / 2.0],
            half: [width / 2.0 + MAX_WALL, depth / 2.0 + MAX_WALL],
            yaw: 0.0,
            z,
        };
        b.push(class, vec![slab], slab, false);
    }
}

fn bed_corner(b: &mut Builder) {
    let (width, depth) = (b.width, b.depth);
    let mut chosen = None;
    let bed = b.place("bed", None, |rng, shape, _| {
        let corner = rng.below(4);
        let (point, pair) = match corner {
            0 => ([0.0, 0.0], [0, 2]),
            1 => ([width, 0.0], [1, 2]),
            2 => ([width, depth], [1, 3]),
            _ => ([0.0, depth], [0, 3]),
        };
        let head = rng.below(2);
        let (_, _, n_head, _) = wall(pair[head], width, depth);
        let (_, _, n_side, _) = wall(pair[1 - head], width, depth);
        let (g_head, g_side) = (rng.range(0.0, 0.05), rng.range(0.0, 0.05));
        let centre = add(
            add(point, n_head, g_head + shape.d / 2.0),
            n_side,
            g_side + shape.w / 2.0,
        );
        chosen = Some((point, n_head, n_side, g_side + shape.w));
        Pose {
            centre,
            front: n_head,
            base: 0.0,
        }
    });
    let Some(bed) = bed else { return };
    let Some((point, n_head, n_side, far_side)) = chosen else {
        return;
    };
    if b.rng.unit() < 0.6 {
        b.place("nightstand", Some(bed), |rng, shape, _| {
            let gap = rng.range(0.02, 0.10);
            let centre = add(
                add(point, n_head, 0.02 + shape.d / 2.0),
                n_side,
                far_side + gap + shape.w / 2.0,
            );
            Pose {
                centre,
                front: n_head,
                base: 0.0,
            }
        });
    }
    let pillows = 1 + b.rng.below(2);
    let bed_box = b.objects[bed as usize].footprint;
    let front = n_head;
    for i in 0..pillows {
        let offset = if pillows == 1 {
            0.0
        } else {
            (i as f32 - 0.5) * bed_box.half[0]
        };
        let across = bed_box.axes()[0];
        b.place("pillow", Some(bed), |_, shape, _| {
            let back = add(
                bed_box.centre,
                front,
                -bed_box.half[1] + 0.1 + shape.d / 2.0,
            );
            Pose {
                centre: add(back, across, offset),
                front,
                base: 0.5,
            }
        });
    }
}

fn desk_and_seat(b: &mut Builder) {
    if b.rng.unit() >= 0.8 {
        return;
    }
    let Some(desk) = b.place("desk", None, |rng, shape, b| b.against_any(rng, shape)) else {
        return;
    };
    if b.rng.unit() >= 0.9 {
        return;
    }
    let d = b.objects[desk as usize].footprint;
    let front = d.axes()[1];
    let across = d.axes()[0];
    b.place("office chair", Some(desk), |rng, shape, _| {
        let distance = d.half[1] + rng.range(0.25, 0.55) + shape.d / 2.0;
        let centre = add(
            add(d.centre, front, distance),
            across,
            rng.range(-0.25, 0.25),
        );
        Pose {
            centre,
            front: turned([-front[0], -front[1]], rng.range(-30.0, 30.0)),
            base: 0.0,
        }
    });
}

fn table_and_chairs(b: &mut Builder) {
    if b.rng.unit() >= 0.8 {
        return;
    }
    let (width, depth) = (b.width, b.depth);
    let Some(table) = b.place("table", None, |rng, _, _| {
        let centre = [
            rng.range(1.2, (width - 1.2).max(1.2)),
            rng.range(1.2, (depth - 1.2).max(1.2)),
        ];
        Pose {
            centre,
            front: turned([0.0, 1.0], rng.range(-45.0, 45.0)),
            base: 0.0,
        }
    }) else {
        return;
    };
    let t = b.objects[table as usize].footprint;
    let [across, out] = t.axes();
    let sides = [
        (out, t.half[1]),
        ([-out[0], -out[1]], t.half[1]),
        (across, t.half[0]),
        ([-across[0], -across[1]], t.half[0]),
    ];
    let chairs = 2 + b.rng.below(3);
    for &(normal, reach) in sides.iter().take(chairs) {
        b.place("chair", Some(table), |rng, shape, _| {
            let distance = reach + rng.range(0.05, 0.25) + shape.d / 2.0;
            let along = [-normal[1], normal[0]];
            let centre = add(add(t.centre, normal, distance), along, rng.range(-0.2, 0.2));
            Pose {
                centre,
                front: turned([-normal[0], -normal[1]], rng.range(-20.0, 20.0)),
                base: 0.0,
            }
        });
    }
}

fn couch_corner(b: &mut Builder) {
    if b.rng.unit() >= 0.7 {
        return;
    }
    let by_wall = b.rng.unit() < 0.5;
    let middle = [b.width / 2.0, b.depth / 2.0];
    let Some(couch) = b.place("couch", None, |rng, shape, b| {
        if by_wall {
            return b.against_any(rng, shape);
        }
        let centre = b.anywhere(rng, shape);
        let to_middle = [middle[0] - centre[0], middle[1] - centre[1]];
        let length = to_middle[0].hypot(to_middle[1]);
        let facing = if length > 1e-3 {
            [to_middle[0] / length, to_middle[1] / length]
        } else {
            [1.0, 0.0]
        };
        Pose {
            centre,
            front: turned(facing, rng.range(-30.0, 30.0)),
            base: 0.0,
        }
    }) else {
        return;
    };
    if b.rng.unit() >= 0.5 {
        return;
    }
    let c = b.objects[couch as usize].footprint;
    let front = c.axes()[1];
    b.place("coffee table", Some(couch), |rng, shape, _| Pose {
        centre: add(
            c.centre,
            front,
            c.half[1] + rng.range(0.35, 0.6) + shape.d / 2.0,
        ),
        front,
        base: 0.0,
    });
}

fn free_standing(b: &mut Builder, class: &'static str) {
    b.place(class, None, |rng, shape, b| Pose {
        centre: b.anywhere(rng, shape),
        front: turned([1.0, 0.0], rng.range(0.0, 360.0)),
        base: 0.0,
    });
}

fn shelves(b: &mut Builder) {
    if b.rng.unit() < 0.7 {
        b.place("cabinet", None, |rng, shape, b| b.against_any(rng, shape));
    }
    if b.rng.unit() >= 0.6 {
        return;
    }
    let divider = b.rng.unit() >= 0.7;
    b.place("bookshelf", None, |rng, shape, b| {
        if !divider {
            return b.against_any(rng, shape);
        }
        let k = rng.below(4);
        let (start, along, inward, length) = wall(k, b.width, b.depth);
        let position = rng.range(shape.d / 2.0, (length - shape.d / 2.0).max(shape.d / 2.0));
        let gap = rng.range(0.0, 0.05);
        let centre = add(add(start, along, position), inward, gap + shape.w / 2.0);
        let front = if rng.below(2) == 0 {
            along
        } else {
            [-along[0], -along[1]]
        };
        Pose {
            centre,
            front,
            base: 0.0,
        }
    });
}

fn small_things(b: &mut Builder) {
    for _ in 0..1 + b.rng.below(3) {
        let by_wall = b.rng.unit() < 0.5;
        b.place("trash can", None, |rng, shape, b| {
            if by_wall {
                b.against_any(rng, shape)
            } else {
                Pose {
                    centre: b.anywhere(rng, shape),
                    front: turned([1.0, 0.0], rng.range(0.0, 360.0)),
                    base: 0.0,
                }
            }
        });
    }
    for _ in 0..1 + b.rng.below(3) {
        free_standing(b, "box");
    }
    for class in ["plant", "lamp"] {
        for _ in 0..b.rng.below(3) {
            b.place(class, None, |rng, shape, b| Pose {
                centre: b.anywhere(rng, shape),
                front: [0.0, 1.0],
                base: 0.0,
            });
        }
    }
}

/// Builds the room of `seed` (docs/sr3d-synth.md), in world coordinates.
pub fn build_sr3d_room(seed: u64) -> Sr3dRoom {
    // A stream of its own: the default layout's draws for the same seed are untouched.
    let mut rng = Rng::new(seed ^ 0x5352_3344_4C41_594F);
    let width = rng.range(4.5, 7.0);
    let depth = rng.range(4.0, 6.0);
    let yaw_deg = rng.range(-45.0, 45.0);
    let mut b = Builder {
        width,
        depth,
        objects: Vec::new(),
        rng,
    };
    walls(&mut b);
    if b.rng.unit() < 0.7 {
        bed_corner(&mut b);
    }
    desk_and_seat(&mut b);
    table_and_chairs(&mut b);
    couch_corner(&mut b);
    if b.rng.unit() < 0.6 {
        free_standing(&mut b, "armchair");
    }
    shelves(&mut b);
    small_things(&mut b);
    let radians = yaw_deg.to_radians();
    let objects = b
        .objects
        .into_iter()
        .map(|o| Object {
            parts: o.parts.iter().map(|p| p.turned(radians)).collect(),
            footprint: o.footprint.turned(radians),
            front: o.front.map(|f| rotate(f, radians)),
            ..o
        })
        .collect();
    Sr3dRoom {
        width,
        depth,
        height: HEIGHT,
        yaw_deg,
        objects,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fronts_are_the_footprints_second_axis_and_seats_face_their_desk() {
        for seed in 0..40 {
            let room = build_sr3d_room(seed);
            assert!((-45.0..45.0).contains(&room.yaw_deg));
            for o in &room.objects {
                if let Some(f) = o.front {
                    let axis = o.footprint.axes()[1];
                    assert!((f[0] - axis[0]).abs() < 1e-5 && (f[1] - axis[1]).abs() < 1e-5);
                }
            }
            let find = |class: &str| room.objects.iter().find(|o| o.class == class);
            if let (Some(desk), Some(seat)) = (find("desk"), find("office chair")) {
                let (d, s) = (desk.footprint.centre, seat.footprint.centre);
                let to_desk = [d[0] - s[0], d[1] - s[1]];
                let f = seat.front.unwrap();
                let cos = (to_desk[0] * f[0] + to_desk[1] * f[1]) / to_desk[0].hypot(to_desk[1]);
                // Turned at most 30 degrees off the desk's normal, and offset along it.
                assert!(cos > 0.7, "seed {seed}: {cos}");
            }
        }
    }

    #[test]
    fn objects_on_the_floor_do_not_overlap() {
        for seed in 0..40 {
            let room = build_sr3d_room(seed);
            let floor: Vec<&Object> = room
                .objects
                .iter()
                .filter(|o| {
                    !matches!(o.class, "wall" | "floor" | "ceiling" | "pillow")
                        && o.footprint.z[0] == 0.0
                })
                .collect();
            for (i, a) in floor.iter().enumerate() {
                for b in &floor[i + 1..] {
                    if a.parent == Some(b.id) || b.parent == Some(a.id) {
                        continue;
                    }
                    assert!(
                        !a.footprint.overlaps(&b.footprint, 0.0),
                        "seed {seed}: {} {} and {} {}",
                        a.class,
                        a.id,
                        b.class,
                        b.id
                    );
                }
            }
        }
    }
}
