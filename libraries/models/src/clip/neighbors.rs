//! The paper's ablation "Extension mechanism impact": the large and huge context crops sized by
//! the masks around a mask (neighbour coverage) instead of by the mask's own box. Two masks of
//! a frame are neighbours when a pixel of one lies within `dilation` pixels (Chebyshev
//! distance) of a pixel of the other, i.e. when one dilated by a (2d + 1) square meets the
//! other; masks that share an edge are neighbours from d = 1 on.

use core3d_api::{BBox2, Mask};

/// `mask` dilated by `dilation` pixels, as a bitmap over its box grown by `dilation` on every
/// side (clipped at 0; the far side is not clipped, pixels beyond the frame stay unset there).
struct Dilated {
    x0: u32,
    y0: u32,
    width: u32,
    height: u32,
    bits: Vec<bool>,
}

impl Dilated {
    fn new(mask: &Mask, dilation: u32) -> Self {
        let x0 = mask.bbox.x0.saturating_sub(dilation);
        let y0 = mask.bbox.y0.saturating_sub(dilation);
        // `dilation` is bounded by the params check; saturate anyway so no input overflows.
        let width = mask.bbox.x1.saturating_add(dilation) - x0;
        let height = mask.bbox.y1.saturating_add(dilation) - y0;
        let index = |x: u32, y: u32| y as usize * width as usize + x as usize;
        // Rows first (each set pixel spreads `dilation` left and right), then columns.
        let mut rows = vec![false; width as usize * height as usize];
        for (x, y) in mask.pixels() {
            let (x, y) = (x - x0, y - y0);
            let from = x.saturating_sub(dilation);
            let to = x.saturating_add(dilation).min(width - 1);
            for spread in from..=to {
                rows[index(spread, y)] = true;
            }
        }
        let mut bits = vec![false; rows.len()];
        for y in 0..height {
            for x in 0..width {
                if rows[index(x, y)] {
                    let from = y.saturating_sub(dilation);
                    let to = y.saturating_add(dilation).min(height - 1);
                    for spread in from..=to {
                        bits[index(x, spread)] = true;
                    }
                }
            }
        }
        Self {
            x0,
            y0,
            width,
            height,
            bits,
        }
    }

    fn meets(&self, other: &Mask) -> bool {
        let (x1, y1) = (
            self.x0.saturating_add(self.width),
            self.y0.saturating_add(self.height),
        );
        let b = other.bbox;
        if b.x1 <= self.x0 || b.x0 >= x1 || b.y1 <= self.y0 || b.y0 >= y1 {
            return false;
        }
        other.pixels().any(|(x, y)| {
            x >= self.x0
                && y >= self.y0
                && x < x1
                && y < y1
                && self.bits[(y - self.y0) as usize * self.width as usize + (x - self.x0) as usize]
        })
    }
}

/// For each mask, the indices of its neighbours (ascending).
pub fn neighbour_sets(masks: &[&Mask], dilation: u32) -> Vec<Vec<usize>> {
    let dilated: Vec<Dilated> = masks.iter().map(|m| Dilated::new(m, dilation)).collect();
    let mut sets = vec![Vec::new(); masks.len()];
    for i in 0..masks.len() {
        for j in i + 1..masks.len() {
            if dilated[i].meets(masks[j]) {
                sets[i].push(j);
                sets[j].push(i);
            }
        }
    }
    for set in &mut sets {
        set.sort_unstable();
    }
    sets
}

/// The neighbours of `index`'s neighbours, with the neighbours themselves and without `index`.
pub fn second_ring(sets: &[Vec<usize>], index: usize) -> Vec<usize> {
    let mut ring: Vec<usize> = sets[index]
        .iter()
        .flat_map(|&n| std::iter::once(n).chain(sets[n].iter().copied()))
        .filter(|&n| n != index)
        .collect();
    ring.sort_unstable();
    ring.dedup();
    ring
}

/// The smallest ratio (at least 1) by which `mask_box` scaled about its centre covers every box
/// of `others`; `None` when there are none.
pub fn covering_ratio(mask_box: BBox2, others: impl IntoIterator<Item = BBox2>) -> Option<f64> {
    let cx = (mask_box.x0 as f64 + mask_box.x1 as f64) / 2.0;
    let cy = (mask_box.y0 as f64 + mask_box.y1 as f64) / 2.0;
    let half_w = mask_box.width().max(1) as f64 / 2.0;
    let half_h = mask_box.height().max(1) as f64 / 2.0;
    others.into_iter().fold(None, |ratio: Option<f64>, other| {
        let reach_x = (cx - other.x0 as f64).max(other.x1 as f64 - cx);
        let reach_y = (cy - other.y0 as f64).max(other.y1 as f64 - cy);
        let needed = (reach_x / half_w).max(reach_y / half_h).max(1.0);
        Some(ratio.map_or(needed, |r| r.max(needed)))
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rect(x0: u32, y0: u32, x1: u32, y1: u32) -> Mask {
        let pixels: Vec<(u32, u32)> = (y0..y1)
            .flat_map(|y| (x0..x1).map(move |x| (x, y)))
            .collect();
        Mask::from_pixels(&pixels, 1.0, 1).expect("non-empty")
    }

    #[test]
    fn neighbours_touch_within_the_dilation() {
        let a = rect(0, 0, 4, 4);
        let adjacent = rect(4, 0, 8, 2); // shares an edge: distance 1
        let gap = rect(10, 0, 12, 2); // columns 8, 9 free: distance 3 from `adjacent`
        let diagonal = rect(5, 5, 6, 6); // (5, 5) is distance 2 from a's (3, 3)
        let masks = [&a, &adjacent, &gap, &diagonal];
        let none: Vec<Vec<usize>> = vec![vec![]; 4];
        assert_eq!(neighbour_sets(&masks, 0), none);
        assert_eq!(
            neighbour_sets(&masks, 1),
            vec![vec![1], vec![0], vec![], vec![]]
        );
        // At 2 the diagonal square reaches a; `adjacent` stays 4 rows away from it.
        assert_eq!(
            neighbour_sets(&masks, 2),
            vec![vec![1, 3], vec![0], vec![], vec![0]]
        );
        assert_eq!(
            neighbour_sets(&masks, 3),
            vec![vec![1, 3], vec![0, 2], vec![1], vec![0]]
        );
        let sets = neighbour_sets(&masks, 3);
        assert_eq!(second_ring(&sets, 0), vec![1, 2, 3]);
        assert_eq!(second_ring(&sets, 2), vec![0, 1]);
    }

    #[test]
    fn the_covering_ratio_by_hand() {
        let mask_box = BBox2 {
            x0: 40,
            y0: 30,
            x1: 50,
            y1: 36,
        };
        // Centre (45, 33), half sizes 5 and 3. A box reaching x = 60: 15 / 5 = 3; y = 40:
        // 7 / 3 = 2.33 -> 3.
        let right = BBox2 {
            x0: 50,
            y0: 30,
            x1: 60,
            y1: 40,
        };
        assert_eq!(covering_ratio(mask_box, [right]), Some(3.0));
        // Inside the box: 1 (never shrinks).
        let inside = BBox2 {
            x0: 42,
            y0: 31,
            x1: 44,
            y1: 33,
        };
        assert_eq!(covering_ratio(mask_box, [inside]), Some(1.0));
        assert_eq!(covering_ratio(mask_box, []), None);
    }
}
