//! Sr3D's allocentric references (referit3d's `allocentric_generator.py`, `hp.yml`,
//! `reference.py`), restated in Rust: the regions beyond each face of an anchor, the point
//! shares that make a target qualify, unique anchors and the template sentences.
//! docs/sr3d-synth.md lists every rule.

use super::obb::{dot, Obb};
use super::rng::Rng;
use super::sr3d_layout::Object;
use std::collections::BTreeMap;

/// `hp.yml`: the regions widen at this angle (degrees) on each side...
pub const ANGLE_DEG: f32 = 10.0;
/// ...over at most this depth (`max_df`, `max_dl`, m)...
pub const MAX_WIDENING: f32 = 1.0;
/// ...then run straight for this much more (`d2`, m).
pub const D2: f32 = 4.0;
/// A target qualifies with more than this share of its points in the region...
pub const POSITIVE_SHARE: f32 = 0.9;
/// ...when every other instance of its class there has less than this share.
pub const NEGATIVE_SHARE: f32 = 0.08;
/// `create_sr3d.py`'s `stimulus_is_too_hard`: classes with more instances take no part.
pub const TOO_HARD: usize = 6;
/// A class is skipped for an anchor when one of its instances covers more than this share
/// of either axis-aligned footprint.
pub const MAX_FOOTPRINT_OVERLAP: f32 = 0.2;
/// Spacing (m) of the points a target's share is counted over.
pub const TARGET_SPACING: f32 = 0.05;

/// `hp.yml`'s `exclude_anchor_instances`.
const EXCLUDED_ANCHORS: &[&str] = &[
    "table",
    "coffee table",
    "dining table",
    "folded table",
    "round table",
    "side table",
    "air hockey table",
    "end table",
    "blanket",
    "stool",
    "bathtub",
];

/// The template set for classes one sits on (`ONLY_INCLUDED_INSTANCES`).
const SEATS: &[&str] = &["couch", "office chair", "chair", "armchair", "sofa chair"];

const STRUCTURE: &[&str] = &["wall", "floor", "ceiling"];

#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub enum Side {
    Front,
    Back,
    Left,
    Right,
}

impl Side {
    pub const ALL: [Side; 4] = [Side::Front, Side::Back, Side::Left, Side::Right];

    pub fn name(self) -> &'static str {
        match self {
            Side::Front => "front",
            Side::Back => "back",
            Side::Left => "left",
            Side::Right => "right",
        }
    }

    /// `references_to_human_language.json`'s relation phrasings.
    fn phrasings(self) -> &'static [&'static str] {
        match self {
            Side::Front => &["in front of"],
            Side::Back => &["on the back of", "behind"],
            Side::Left => &["on the left of", "to the left of", "on the left side of"],
            Side::Right => &["on the right of", "to the right of", "on the right side of"],
        }
    }
}

/// A convex region of the anchor's frame, its corners in order around it.
#[derive(Clone, Debug, PartialEq)]
pub struct Region(pub Vec<[f32; 2]>);

impl Region {
    /// Strictly inside (as shapely's `contains`): the boundary is outside.
    pub fn contains(&self, p: [f32; 2]) -> bool {
        let n = self.0.len();
        let crosses: Vec<f32> = (0..n)
            .map(|i| {
                let (a, b) = (self.0[i], self.0[(i + 1) % n]);
                (b[0] - a[0]) * (p[1] - a[1]) - (b[1] - a[1]) * (p[0] - a[0])
            })
            .collect();
        crosses.iter().all(|&c| c > 0.0) || crosses.iter().all(|&c| c < 0.0)
    }
}

/// The four regions of an anchor whose box spans `[xmin, xmax] x [ymin, ymax]` in its own
/// frame (front face at `xmin`, left at `ymax`), as `get_anchor_sections` builds them.
pub fn regions(xmin: f32, xmax: f32, ymin: f32, ymax: f32) -> [(Side, Region); 4] {
    let t = ANGLE_DEG.to_radians().tan();
    let df = (2.0 * (xmax - xmin)).min(MAX_WIDENING);
    let dl = (2.0 * (ymax - ymin)).min(MAX_WIDENING);
    let (wf, wl) = (t * df, t * dl);
    let front = Region(vec![
        [xmin, ymin],
        [xmin, ymax],
        [xmin - df, ymax + wf],
        [xmin - df - D2, ymax + wf],
        [xmin - df - D2, ymin - wf],
        [xmin - df, ymin - wf],
    ]);
    let back = Region(vec![
        [xmax, ymin],
        [xmax, ymax],
        [xmax + df, ymax + wf],
        [xmax + df + D2, ymax + wf],
        [xmax + df + D2, ymin - wf],
        [xmax + df, ymin - wf],
    ]);
    let left = Region(vec![
        [xmin, ymax],
        [xmax, ymax],
        [xmax + wl, ymax + dl],
        [xmax + wl, ymax + dl + D2],
        [xmin - wl, ymax + dl + D2],
        [xmin - wl, ymax + dl],
    ]);
    let right = Region(vec![
        [xmin, ymin],
        [xmax, ymin],
        [xmax + wl, ymin - dl],
        [xmax + wl, ymin - dl - D2],
        [xmin - wl, ymin - dl - D2],
        [xmin - wl, ymin - dl],
    ]);
    [
        (Side::Front, front),
        (Side::Back, back),
        (Side::Left, left),
        (Side::Right, right),
    ]
}

/// A world point in the anchor's Sr3D frame: `x` against its front, `y` to the left of an
/// observer facing that front.
pub fn anchor_frame(footprint: &Obb, p: [f32; 2]) -> [f32; 2] {
    let [left, front] = footprint.axes();
    let offset = [p[0] - footprint.centre[0], p[1] - footprint.centre[1]];
    [-dot(offset, front), dot(offset, left)]
}

/// Which region of the anchor each point falls in (`None`: the grey area).
pub fn side_counts(
    footprint: &Obb,
    regions: &[(Side, Region); 4],
    points: &[[f32; 3]],
) -> BTreeMap<Side, usize> {
    let mut counts = BTreeMap::new();
    for p in points {
        let local = anchor_frame(footprint, [p[0], p[1]]);
        if let Some((side, _)) = regions.iter().find(|(_, r)| r.contains(local)) {
            *counts.entry(*side).or_insert(0) += 1;
        }
    }
    counts
}

/// The one instance that qualifies for a region, given each instance's (id, points in the
/// region, points in all): exactly one above `POSITIVE_SHARE`, every other instance with
/// points there below `NEGATIVE_SHARE`.
pub fn qualifying(shares: &[(u32, usize, usize)]) -> Option<u32> {
    let present: Vec<(u32, f32)> = shares
        .iter()
        .filter(|(_, inside, _)| *inside > 0)
        .map(|&(id, inside, total)| (id, inside as f32 / total.max(1) as f32))
        .collect();
    let occupying: Vec<u32> = present
        .iter()
        .filter(|(_, share)| *share > POSITIVE_SHARE)
        .map(|(id, _)| *id)
        .collect();
    let clear = present
        .iter()
        .filter(|(_, share)| *share < NEGATIVE_SHARE)
        .count();
    (occupying.len() == 1 && clear == present.len() - 1).then(|| occupying[0])
}

/// Overlap of two axis-aligned footprints as shares of each one's area (`iou_2d`'s
/// `i_ratios`).
pub fn footprint_shares(a: ([f32; 3], [f32; 3]), b: ([f32; 3], [f32; 3])) -> [f32; 2] {
    let o = |k: usize| (a.1[k].min(b.1[k]) - a.0[k].max(b.0[k])).max(0.0);
    let inter = o(0) * o(1);
    let area = |x: ([f32; 3], [f32; 3])| ((x.1[0] - x.0[0]) * (x.1[1] - x.0[1])).max(1e-9);
    [inter / area(a), inter / area(b)]
}

/// One allocentric reference.
#[derive(Clone, Debug, PartialEq)]
pub struct Reference {
    pub target: u32,
    pub anchor: u32,
    pub side: Side,
}

fn counts(objects: &[Object]) -> BTreeMap<&'static str, Vec<&Object>> {
    let mut by_class: BTreeMap<&'static str, Vec<&Object>> = BTreeMap::new();
    for o in objects.iter().filter(|o| !STRUCTURE.contains(&o.class)) {
        by_class.entry(o.class).or_default().push(o);
    }
    by_class
}

/// The anchors of Sr3D's rule: a front, a class that occurs once, not excluded.
pub fn anchors(objects: &[Object]) -> Vec<&Object> {
    counts(objects)
        .into_values()
        .filter(|v| v.len() == 1)
        .map(|v| v[0])
        .filter(|o| o.front.is_some() && !EXCLUDED_ANCHORS.contains(&o.class))
        .collect()
}

/// Every allocentric reference of a room, anchors by id, classes by name, sides in
/// `Side::ALL` order.
pub fn references(objects: &[Object]) -> Vec<Reference> {
    let by_class = counts(objects);
    let mut anchors = anchors(objects);
    anchors.sort_by_key(|a| a.id);
    let points: BTreeMap<u32, Vec<[f32; 3]>> = by_class
        .values()
        .filter(|v| (2..=TOO_HARD).contains(&v.len()))
        .flatten()
        .map(|o| {
            let p = o
                .parts
                .iter()
                .flat_map(|part| part.surface_points(TARGET_SPACING, false))
                .collect();
            (o.id, p)
        })
        .collect();
    let mut found = Vec::new();
    for anchor in anchors {
        let f = &anchor.footprint;
        let anchor_regions = regions(-f.half[1], f.half[1], -f.half[0], f.half[0]);
        for (class, targets) in &by_class {
            if !(2..=TOO_HARD).contains(&targets.len()) || *class == anchor.class {
                continue;
            }
            let overlapping = targets.iter().any(|t| {
                footprint_shares(t.aabb(), anchor.aabb())
                    .iter()
                    .any(|&s| s > MAX_FOOTPRINT_OVERLAP)
            });
            if overlapping {
                continue;
            }
            let per_target: Vec<(u32, BTreeMap<Side, usize>, usize)> = targets
                .iter()
                .map(|t| {
                    let p = &points[&t.id];
                    (t.id, side_counts(f, &anchor_regions, p), p.len())
                })
                .collect();
            for side in Side::ALL {
                let shares: Vec<(u32, usize, usize)> = per_target
                    .iter()
                    .map(|(id, c, total)| (*id, c.get(&side).copied().unwrap_or(0), *total))
                    .collect();
                if let Some(target) = qualifying(&shares) {
                    found.push(Reference {
                        target,
                        anchor: anchor.id,
                        side,
                    });
                }
            }
        }
    }
    // `force_uniqueness`: a (target class, anchor class, relation) that occurs twice goes.
    let class_of = |id: u32| objects[id as usize].class;
    let key = |r: &Reference| (class_of(r.target), class_of(r.anchor), r.side);
    let mut seen: BTreeMap<(&str, &str, Side), usize> = BTreeMap::new();
    for r in &found {
        *seen.entry(key(r)).or_insert(0) += 1;
    }
    found.retain(|r| seen[&key(r)] == 1);
    found
}

/// The utterances of a reference (`to_human_language` with one sample per context): one
/// sentence of every template set whose conditions hold, for every phrasing of the relation;
/// a front reference stops at its one set.
pub fn utterances(target: &str, anchor: &str, side: Side, rng: &mut Rng) -> Vec<String> {
    let sets: Vec<Vec<String>> = if side == Side::Front {
        vec![["choose", "select", "find"]
            .iter()
            .map(|verb| format!("{verb} the {target} that is %relation% the {anchor}"))
            .collect()]
    } else {
        let mut sets: Vec<Vec<String>> = ["looking at", "facing"]
            .iter()
            .map(|lead| {
                vec![
                    format!("{lead} the front of the {anchor}, choose the {target} that is %relation% it"),
                    format!("{lead} the front of the {anchor}, select the {target} that is %relation% it"),
                    format!("{lead} the front of the {anchor}, pick the {target} that is %relation% the {anchor}"),
                ]
            })
            .collect();
        if SEATS.contains(&anchor) {
            sets.push(
                ["facing", "looking"]
                    .iter()
                    .map(|lead| format!("{lead} the {anchor} from the side you sit on it, choose the {target} that is %relation% this {anchor}"))
                    .collect(),
            );
        }
        sets
    };
    let mut out = Vec::new();
    for set in sets {
        let sentence = &set[rng.below(set.len())];
        for phrase in side.phrasings() {
            out.push(sentence.replace("%relation%", phrase));
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    // A 1 m deep, 2 m wide anchor: x in [-0.5, 0.5], y in [-1, 1]. df = min(2 x 1, 1) = 1,
    // dl = min(2 x 2, 1) = 1, widening tan 10° x 1 = 0.1763.
    fn anchor_regions() -> [(Side, Region); 4] {
        regions(-0.5, 0.5, -1.0, 1.0)
    }

    fn side_of(p: [f32; 2]) -> Option<Side> {
        anchor_regions()
            .iter()
            .find(|(_, r)| r.contains(p))
            .map(|(s, _)| *s)
    }

    #[test]
    fn points_fall_in_the_region_beyond_each_face() {
        assert_eq!(side_of([-1.0, 0.0]), Some(Side::Front));
        assert_eq!(side_of([1.0, 0.0]), Some(Side::Back));
        assert_eq!(side_of([0.0, 1.5]), Some(Side::Left));
        assert_eq!(side_of([0.0, -1.5]), Some(Side::Right));
        // Inside the anchor, and on its face: the grey area.
        assert_eq!(side_of([0.0, 0.0]), None);
        assert_eq!(side_of([-0.5, 0.0]), None);
        // 5 m out front (df 1 + d2 4 = 5 from the face at -0.5): just inside, just outside.
        assert_eq!(side_of([-5.49, 0.0]), Some(Side::Front));
        assert_eq!(side_of([-5.51, 0.0]), None);
    }

    #[test]
    fn the_region_widens_at_ten_degrees_then_runs_straight() {
        // 0.5 m beyond the front face the region reaches 1 + 0.5 tan 10° = 1.0882 across.
        assert_eq!(side_of([-1.0, 1.08]), Some(Side::Front));
        assert_eq!(side_of([-1.0, 1.10]), None);
        // Past df (1 m beyond the face) it stays 1 + 0.1763 = 1.1763 wide.
        assert_eq!(side_of([-3.0, 1.17]), Some(Side::Front));
        assert_eq!(side_of([-3.0, 1.19]), None);
        // A thin anchor (0.2 m deep): df = 0.4, so the front widens only to 1 + 0.4 x 0.1763
        // = 1.0705 and ends 4.4 m beyond the face at -0.1.
        let thin = regions(-0.1, 0.1, -1.0, 1.0);
        let front = &thin[0].1;
        assert!(front.contains([-2.0, 1.07]) && !front.contains([-2.0, 1.075]));
        assert!(front.contains([-4.49, 0.0]) && !front.contains([-4.51, 0.0]));
        // The left region of the wide anchor widens along x: 0.5 m out it reaches
        // x = 0.5 + 0.0882 = 0.5882.
        assert_eq!(side_of([0.58, 1.5]), Some(Side::Left));
        assert_eq!(side_of([0.60, 1.5]), None);
    }

    #[test]
    fn a_target_qualifies_by_its_share_of_points() {
        // 91 of 100 points inside: qualifies; 90 of 100 is not more than 0.9.
        assert_eq!(qualifying(&[(7, 91, 100)]), Some(7));
        assert_eq!(qualifying(&[(7, 90, 100)]), None);
        // Another instance with 7 of 100 (below 0.08) there: still unique; with 8: not.
        assert_eq!(qualifying(&[(7, 95, 100), (8, 7, 100)]), Some(7));
        assert_eq!(qualifying(&[(7, 95, 100), (8, 8, 100)]), None);
        // An instance with no point in the region does not count.
        assert_eq!(qualifying(&[(7, 95, 100), (8, 0, 100)]), Some(7));
        // Two occupying: ambiguous.
        assert_eq!(qualifying(&[(7, 95, 100), (8, 100, 100)]), None);
    }

    #[test]
    fn anchor_frame_puts_the_front_at_minus_x_and_the_left_at_plus_y() {
        // Front +y in the world: the observer facing it looks along -y, their left is +x.
        let footprint = Obb {
            centre: [1.0, 1.0],
            half: [0.5, 0.25],
            yaw: 0.0,
            z: [0.0, 1.0],
        };
        assert_eq!(footprint.axes()[1], [-0.0, 1.0]);
        assert_eq!(anchor_frame(&footprint, [1.0, 3.0]), [-2.0, 0.0]);
        assert_eq!(anchor_frame(&footprint, [3.0, 1.0]), [0.0, 2.0]);
    }

    #[test]
    fn footprint_shares_are_per_area() {
        // 1 x 1 and 2 x 2 squares sharing a 0.5 x 1 strip: 0.5 of the first, 0.125 of the second.
        let a = ([0.0, 0.0, 0.0], [1.0, 1.0, 1.0]);
        let b = ([0.5, 0.0, 0.0], [2.5, 2.0, 1.0]);
        assert_eq!(footprint_shares(a, b), [0.5, 0.125]);
    }

    #[test]
    fn templates_give_one_sentence_per_set_and_phrasing() {
        let mut rng = Rng::new(1);
        // Left of a seat: 3 sets x 3 phrasings.
        let seat = utterances("box", "armchair", Side::Left, &mut rng);
        assert_eq!(seat.len(), 9);
        assert!(seat
            .iter()
            .any(|u| u.contains("from the side you sit on it")));
        // Behind a cabinet: 2 sets x 2 phrasings.
        assert_eq!(utterances("box", "cabinet", Side::Back, &mut rng).len(), 4);
        let front = utterances("box", "cabinet", Side::Front, &mut rng);
        assert_eq!(front.len(), 1);
        assert!(
            front[0].ends_with("the box that is in front of the cabinet"),
            "{front:?}"
        );
    }
}
