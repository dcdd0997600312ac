//! A procedural room: walls, floor, ceiling and furniture of several classes built from
//! axis-aligned boxes, some stacked on others, some against walls with a known front.

use super::rng::Rng;

/// One box of an object's geometry, in world coordinates (z up).
#[derive(Clone, Debug)]
pub struct Part {
    pub min: [f32; 3],
    pub max: [f32; 3],
    pub instance: u32,
    pub class: u32,
    pub color: [f32; 3],
    /// 0 plain, 1 checker, 2 stripes.
    pub texture: u8,
}

/// One object instance.
#[derive(Clone, Debug)]
pub struct Instance {
    pub id: u32,
    pub class: u32,
    pub min: [f32; 3],
    pub max: [f32; 3],
    /// Unit horizontal direction out of the object's front, for furniture that has one.
    pub front: Option<[f32; 2]>,
}

pub struct Room {
    pub width: f32,
    pub depth: f32,
    pub height: f32,
    pub parts: Vec<Part>,
    pub instances: Vec<Instance>,
}

/// Class names; ids are positions + 1 (0 means nothing).
pub const CLASSES: &[&str] = &[
    "wall",
    "floor",
    "ceiling",
    "bed",
    "pillow",
    "nightstand",
    "lamp",
    "table",
    "chair",
    "box",
    "sofa",
    "cushion",
    "cabinet",
    "bookshelf",
    "trash can",
    "picture",
];

pub fn class_id(name: &str) -> u32 {
    super::class_id_in(CLASSES, name)
}

/// A part in an object's local frame: x across (left to right seen from the front), y from
/// the back (0) to the front, z up from the object's base.
struct LocalBox {
    min: [f32; 3],
    max: [f32; 3],
}

fn local(min: [f32; 3], max: [f32; 3]) -> LocalBox {
    LocalBox { min, max }
}

/// The parts and footprint (width across, depth) of each furniture class.
fn shape(class: &str, rng: &mut Rng) -> (Vec<LocalBox>, f32, f32) {
    let s = rng.range(0.9, 1.1);
    match class {
        "bed" => {
            let (w, d) = (1.6 * s, 2.0 * s);
            (
                vec![
                    local([0.0, 0.0, 0.0], [w, d, 0.5]),
                    local([0.0, 0.0, 0.5], [w, 0.08, 1.0]),
                ],
                w,
                d,
            )
        }
        "nightstand" => (
            vec![local([0.0, 0.0, 0.0], [0.45 * s, 0.4 * s, 0.55])],
            0.45 * s,
            0.4 * s,
        ),
        "table" => {
            let (w, d, h) = (1.3 * s, 0.8 * s, 0.75);
            let leg = 0.06;
            let mut parts = vec![local([0.0, 0.0, h - 0.05], [w, d, h])];
            for (x, y) in [
                (0.0, 0.0),
                (w - leg, 0.0),
                (0.0, d - leg),
                (w - leg, d - leg),
            ] {
                parts.push(local([x, y, 0.0], [x + leg, y + leg, h - 0.05]));
            }
            (parts, w, d)
        }
        "chair" => {
            let w = 0.45 * s;
            (
                vec![
                    local([0.0, 0.0, 0.0], [w, w, 0.45]),
                    local([0.0, 0.0, 0.45], [w, 0.06, 0.9]),
                ],
                w,
                w,
            )
        }
        "sofa" => {
            let (w, d) = (2.0 * s, 0.9 * s);
            (
                vec![
                    local([0.0, 0.0, 0.0], [w, d, 0.42]),
                    local([0.0, 0.0, 0.42], [w, 0.2, 0.85]),
                    local([0.0, 0.2, 0.42], [0.15, d, 0.6]),
                    local([w - 0.15, 0.2, 0.42], [w, d, 0.6]),
                ],
                w,
                d,
            )
        }
        "cabinet" => (
            vec![local([0.0, 0.0, 0.0], [0.8 * s, 0.45, 1.8 * s])],
            0.8 * s,
            0.45,
        ),
        "bookshelf" => {
            let (w, d, h) = (1.0 * s, 0.35, 2.0);
            let mut parts = vec![local([0.0, 0.0, 0.0], [w, 0.03, h])];
            for side in [0.0, w - 0.03] {
                parts.push(local([side, 0.03, 0.0], [side + 0.03, d, h]));
            }
            for shelf in 0..5 {
                let z = shelf as f32 * 0.48;
                parts.push(local([0.03, 0.03, z], [w - 0.03, d, z + 0.03]));
            }
            (parts, w, d)
        }
        "lamp" => (
            vec![
                local([0.1, 0.1, 0.0], [0.2, 0.2, 1.3]),
                local([0.0, 0.0, 1.3], [0.3, 0.3, 1.55]),
            ],
            0.3,
            0.3,
        ),
        "trash can" => (vec![local([0.0, 0.0, 0.0], [0.32, 0.32, 0.42])], 0.32, 0.32),
        "box" => {
            let (w, d, h) = (
                rng.range(0.3, 0.45),
                rng.range(0.3, 0.45),
                rng.range(0.2, 0.35),
            );
            (vec![local([0.0, 0.0, 0.0], [w, d, h])], w, d)
        }
        _ => (vec![local([0.0, 0.0, 0.0], [0.4, 0.4, 0.4])], 0.4, 0.4),
    }
}

fn class_color(class: &str, rng: &mut Rng) -> [f32; 3] {
    let base: [f32; 3] = match class {
        "wall" => [0.85, 0.83, 0.78],
        "floor" => [0.55, 0.42, 0.3],
        "ceiling" => [0.95, 0.95, 0.95],
        "bed" => [0.3, 0.4, 0.7],
        "pillow" => [0.95, 0.9, 0.8],
        "sofa" => [0.6, 0.2, 0.2],
        "cushion" => [0.9, 0.7, 0.2],
        "table" | "nightstand" | "bookshelf" => [0.6, 0.45, 0.25],
        "chair" => [0.2, 0.5, 0.3],
        "cabinet" => [0.75, 0.75, 0.7],
        "lamp" => [0.9, 0.85, 0.5],
        "trash can" => [0.3, 0.3, 0.35],
        "box" => [0.7, 0.55, 0.35],
        "picture" => [0.2, 0.6, 0.8],
        _ => [0.5, 0.5, 0.5],
    };
    let jitter = |v: f32, rng: &mut Rng| (v + rng.range(-0.08, 0.08)).clamp(0.05, 1.0);
    [
        jitter(base[0], rng),
        jitter(base[1], rng),
        jitter(base[2], rng),
    ]
}

struct Builder {
    parts: Vec<Part>,
    instances: Vec<Instance>,
}

impl Builder {
    fn add_box(&mut self, class: &str, min: [f32; 3], max: [f32; 3], rng: &mut Rng) -> u32 {
        self.add(class, vec![(min, max)], None, rng)
    }

    fn add(
        &mut self,
        class: &str,
        boxes: Vec<([f32; 3], [f32; 3])>,
        front: Option<[f32; 2]>,
        rng: &mut Rng,
    ) -> u32 {
        let id = self.instances.len() as u32;
        let class_number = class_id(class);
        let color = class_color(class, rng);
        let texture = rng.below(3) as u8;
        let mut low = [f32::INFINITY; 3];
        let mut high = [f32::NEG_INFINITY; 3];
        for (min, max) in boxes {
            for a in 0..3 {
                low[a] = low[a].min(min[a]);
                high[a] = high[a].max(max[a]);
            }
            self.parts.push(Part {
                min,
                max,
                instance: id,
                class: class_number,
                color,
                texture,
            });
        }
        self.instances.push(Instance {
            id,
            class: class_number,
            min: low,
            max: high,
            front,
        });
        id
    }
}

/// Places a local shape with its back at `back` (a point on a wall, at floor level) facing
/// `front` (an axis direction), its left-right centre at `back`.
fn placed(
    parts: &[LocalBox],
    width: f32,
    back: [f32; 3],
    front: [f32; 2],
) -> Vec<([f32; 3], [f32; 3])> {
    // Across axis: the object's right when seen from the front.
    let across = [front[1], -front[0]];
    let map = |p: [f32; 3]| {
        let u = p[0] - width / 2.0;
        [
            back[0] - across[0] * u + front[0] * p[1],
            back[1] - across[1] * u + front[1] * p[1],
            back[2] + p[2],
        ]
    };
    parts
        .iter()
        .map(|b| {
            let (a, c) = (map(b.min), map(b.max));
            (
                [a[0].min(c[0]), a[1].min(c[1]), a[2]],
                [a[0].max(c[0]), a[1].max(c[1]), c[2]],
            )
        })
        .collect()
}

fn overlaps(a_min: [f32; 3], a_max: [f32; 3], taken: &[([f32; 2], [f32; 2])], margin: f32) -> bool {
    taken.iter().any(|(min, max)| {
        a_min[0] < max[0] + margin
            && a_max[0] > min[0] - margin
            && a_min[1] < max[1] + margin
            && a_max[1] > min[1] - margin
    })
}

fn footprint(boxes: &[([f32; 3], [f32; 3])]) -> ([f32; 3], [f32; 3]) {
    let mut low = [f32::INFINITY; 3];
    let mut high = [f32::NEG_INFINITY; 3];
    for (min, max) in boxes {
        for a in 0..3 {
            low[a] = low[a].min(min[a]);
            high[a] = high[a].max(max[a]);
        }
    }
    (low, high)
}

/// Builds the room for `seed`.
pub fn build_room(seed: u64) -> Room {
    let mut rng = Rng::new(seed);
    let width = rng.range(5.5, 7.0);
    let depth = rng.range(4.8, 6.0);
    let height = 2.7;
    let mut b = Builder {
        parts: Vec::new(),
        instances: Vec::new(),
    };
    let t = 0.1;
    b.add_box("floor", [-t, -t, -t], [width + t, depth + t, 0.0], &mut rng);
    b.add_box(
        "ceiling",
        [-t, -t, height],
        [width + t, depth + t, height + t],
        &mut rng,
    );
    b.add_box("wall", [-t, -t, 0.0], [0.0, depth + t, height], &mut rng);
    b.add_box(
        "wall",
        [width, -t, 0.0],
        [width + t, depth + t, height],
        &mut rng,
    );
    b.add_box("wall", [0.0, -t, 0.0], [width, 0.0, height], &mut rng);
    b.add_box(
        "wall",
        [0.0, depth, 0.0],
        [width, depth + t, height],
        &mut rng,
    );

    // Walls as (a point at their middle, the direction into the room, their length).
    let walls = [
        ([0.0, depth / 2.0], [1.0f32, 0.0f32], depth),
        ([width, depth / 2.0], [-1.0, 0.0], depth),
        ([width / 2.0, 0.0], [0.0, 1.0], width),
        ([width / 2.0, depth], [0.0, -1.0], width),
    ];
    let mut taken: Vec<([f32; 2], [f32; 2])> = Vec::new();
    let against_wall = |class: &str,
                        b: &mut Builder,
                        rng: &mut Rng,
                        taken: &mut Vec<([f32; 2], [f32; 2])>|
     -> Option<u32> {
        let (parts, w, _) = shape(class, rng);
        for _ in 0..40 {
            let (middle, inward, length) = walls[rng.below(4)];
            let along = [inward[1], -inward[0]];
            let offset = rng.range(-length / 2.0 + w / 2.0 + 0.2, length / 2.0 - w / 2.0 - 0.2);
            let back = [
                middle[0] + along[0] * offset,
                middle[1] + along[1] * offset,
                0.0,
            ];
            let boxes = placed(&parts, w, back, inward);
            let (min, max) = footprint(&boxes);
            if min[0] < -0.01 || min[1] < -0.01 || max[0] > width + 0.01 || max[1] > depth + 0.01 {
                continue;
            }
            if overlaps(min, max, taken, 0.15) {
                continue;
            }
            taken.push(([min[0], min[1]], [max[0], max[1]]));
            return Some(b.add(class, boxes, Some(inward), rng));
        }
        None
    };

    let bed = against_wall("bed", &mut b, &mut rng, &mut taken);
    let sofa = against_wall("sofa", &mut b, &mut rng, &mut taken);
    let nightstand = against_wall("nightstand", &mut b, &mut rng, &mut taken);
    against_wall("cabinet", &mut b, &mut rng, &mut taken);
    against_wall("bookshelf", &mut b, &mut rng, &mut taken);
    against_wall("lamp", &mut b, &mut rng, &mut taken);
    against_wall("trash can", &mut b, &mut rng, &mut taken);
    against_wall("trash can", &mut b, &mut rng, &mut taken);

    // Stacked objects: a pillow and a cushion on the bed, a cushion on the sofa, a small lamp
    // on the nightstand.
    let on_top =
        |b: &mut Builder, rng: &mut Rng, base: Option<u32>, class: &str, size: [f32; 3]| {
            let Some(base) = base else { return };
            let base = b.instances[base as usize].clone();
            let cx = rng.range(
                base.min[0] + size[0] / 2.0 + 0.05,
                base.max[0] - size[0] / 2.0 - 0.05,
            );
            let cy = rng.range(
                base.min[1] + size[1] / 2.0 + 0.05,
                base.max[1] - size[1] / 2.0 - 0.05,
            );
            let (x, y) = (
                cx.min(base.max[0]).max(base.min[0]),
                cy.min(base.max[1]).max(base.min[1]),
            );
            let top = base.top_at(&b.parts, x, y);
            b.add_box(
                class,
                [x - size[0] / 2.0, y - size[1] / 2.0, top],
                [x + size[0] / 2.0, y + size[1] / 2.0, top + size[2]],
                rng,
            );
        };
    on_top(&mut b, &mut rng, bed, "pillow", [0.5, 0.35, 0.14]);
    on_top(&mut b, &mut rng, bed, "cushion", [0.4, 0.4, 0.12]);
    on_top(&mut b, &mut rng, sofa, "cushion", [0.4, 0.4, 0.14]);
    on_top(&mut b, &mut rng, nightstand, "lamp", [0.2, 0.2, 0.35]);

    // A picture above the bed and one on another wall.
    if let Some(bed) = bed {
        let bed = b.instances[bed as usize].clone();
        if let Some(front) = bed.front {
            let (cx, cy) = (
                (bed.min[0] + bed.max[0]) / 2.0,
                (bed.min[1] + bed.max[1]) / 2.0,
            );
            let wall_x = if front[0] > 0.0 {
                0.0
            } else if front[0] < 0.0 {
                width
            } else {
                cx
            };
            let wall_y = if front[1] > 0.0 {
                0.0
            } else if front[1] < 0.0 {
                depth
            } else {
                cy
            };
            let (half_w, thick) = (0.4, 0.03);
            let (min, max) = if front[0] != 0.0 {
                let x0 = if front[0] > 0.0 {
                    wall_x
                } else {
                    wall_x - thick
                };
                ([x0, cy - half_w, 1.3], [x0 + thick, cy + half_w, 1.8])
            } else {
                let y0 = if front[1] > 0.0 {
                    wall_y
                } else {
                    wall_y - thick
                };
                ([cx - half_w, y0, 1.3], [cx + half_w, y0 + thick, 1.8])
            };
            b.add_box("picture", min, max, &mut rng);
        }
    }
    // The second picture goes where no furniture stands against the wall below it.
    let mut second = None;
    for _ in 0..40 {
        let (middle, inward, length) = walls[rng.below(4)];
        let along = [inward[1], -inward[0]];
        let offset = rng.range(-length / 2.0 + 0.5, length / 2.0 - 0.5);
        let p = [middle[0] + along[0] * offset, middle[1] + along[1] * offset];
        let (min, max) = if inward[0] != 0.0 {
            let x0 = if inward[0] > 0.0 { 0.0 } else { width - 0.03 };
            ([x0, p[1] - 0.3, 1.4], [x0 + 0.03, p[1] + 0.3, 1.8])
        } else {
            let y0 = if inward[1] > 0.0 { 0.0 } else { depth - 0.03 };
            ([p[0] - 0.3, y0, 1.4], [p[0] + 0.3, y0 + 0.03, 1.8])
        };
        let clear = !b.parts.iter().any(|part| {
            part.class != class_id("wall")
                && part.class != class_id("floor")
                && part.class != class_id("ceiling")
                && part.min[0] < max[0] + 0.05
                && part.max[0] > min[0] - 0.05
                && part.min[1] < max[1] + 0.05
                && part.max[1] > min[1] - 0.05
                && part.max[2] > min[2] - 0.3
        });
        if clear {
            second = Some((min, max));
            break;
        }
    }
    if let Some((min, max)) = second {
        b.add_box("picture", min, max, &mut rng);
    }

    // A table in the middle with chairs around it and a box on it; another box on the floor.
    let (tw, td) = (1.3, 0.8);
    let mut centre = [
        width / 2.0 + rng.range(-0.4, 0.4),
        depth / 2.0 + rng.range(-0.3, 0.3),
    ];
    for _ in 0..20 {
        let min = [centre[0] - tw / 2.0 - 0.6, centre[1] - td / 2.0 - 0.6, 0.0];
        let max = [centre[0] + tw / 2.0 + 0.6, centre[1] + td / 2.0 + 0.6, 0.0];
        if !overlaps(min, max, &taken, 0.0) {
            break;
        }
        centre = [rng.range(1.5, width - 1.5), rng.range(1.5, depth - 1.5)];
    }
    let (table_parts, table_w, _) = shape("table", &mut rng);
    let table_back = [centre[0], centre[1] - td / 2.0, 0.0];
    let table = b.add(
        "table",
        placed(&table_parts, table_w, table_back, [0.0, 1.0]),
        None,
        &mut rng,
    );
    let table_box = b.instances[table as usize].clone();
    taken.push((
        [table_box.min[0], table_box.min[1]],
        [table_box.max[0], table_box.max[1]],
    ));
    let chair_count = 2 + rng.below(2);
    let seats = [
        (
            [centre[0] - 0.35, table_box.min[1] - 0.35],
            [0.0f32, 1.0f32],
        ),
        ([centre[0] + 0.35, table_box.max[1] + 0.35], [0.0, -1.0]),
        ([table_box.max[0] + 0.35, centre[1]], [-1.0, 0.0]),
    ];
    for &(position, facing) in seats.iter().take(chair_count) {
        let (parts, w, _) = shape("chair", &mut rng);
        // A chair's "back" is the side away from the table; its front faces the table.
        let back = [
            position[0] - facing[0] * w / 2.0,
            position[1] - facing[1] * w / 2.0,
            0.0,
        ];
        b.add(
            "chair",
            placed(&parts, w, back, facing),
            Some(facing),
            &mut rng,
        );
    }
    on_top(&mut b, &mut rng, Some(table), "box", [0.35, 0.3, 0.25]);
    for _ in 0..30 {
        let (x, y) = (rng.range(0.5, width - 0.5), rng.range(0.5, depth - 0.5));
        let (min, max) = ([x - 0.2, y - 0.2, 0.0], [x + 0.2, y + 0.2, 0.3]);
        if !overlaps(min, max, &taken, 0.3) {
            b.add_box("box", min, max, &mut rng);
            break;
        }
    }
    Room {
        width,
        depth,
        height,
        parts: b.parts,
        instances: b.instances,
    }
}

impl Instance {
    /// Height of the highest part of this instance above (x, y): where something placed there
    /// rests.
    fn top_at(&self, parts: &[Part], x: f32, y: f32) -> f32 {
        parts
            .iter()
            .filter(|p| {
                p.instance == self.id
                    && p.min[0] <= x
                    && x <= p.max[0]
                    && p.min[1] <= y
                    && y <= p.max[1]
            })
            .map(|p| p.max[2])
            .fold(self.min[2], f32::max)
    }
}
