//! SAM's automatic-mask-generation post-processing (Kirillov et al. 2023, the
//! `SamAutomaticMaskGenerator` of the `segment-anything` package), independent of any model:
//! the prompt grid, the stability score, binarising full-resolution logits, box NMS and the
//! minimum-region clean-up. Conventions follow SAM's code where they change which masks
//! survive (strict `>` thresholds, boxes with inclusive maxima for NMS), so that core3d and
//! PyTorch keep the same masks.

use core3d_api::{BBox2, Mask};
use std::collections::VecDeque;

/// The prompt points of SAM's grid, in frame pixels, row by row (x varies fastest): cell
/// centres `(i + 0.5) / n` of an n x n grid over the unit square, scaled by (width, height).
pub fn point_grid(points_per_side: u32, width: u32, height: u32) -> Vec<[f32; 2]> {
    let n = points_per_side as usize;
    let along: Vec<f64> = (0..n).map(|i| (i as f64 + 0.5) / n as f64).collect();
    let mut points = Vec::with_capacity(n * n);
    for &y in &along {
        for &x in &along {
            points.push([(x * width as f64) as f32, (y * height as f64) as f32]);
        }
    }
    points
}

/// SAM's stability score of one mask's logits: the IoU of the mask thresholded at
/// `mask_threshold + offset` with the one thresholded at `mask_threshold - offset`, i.e.
/// `#(l > t + o) / #(l > t - o)`. An empty wider mask scores 0 (SAM's 0/0 fails every
/// threshold too).
pub fn stability_score(logits: &[f32], mask_threshold: f32, offset: f32) -> f32 {
    let (high, low) = (mask_threshold + offset, mask_threshold - offset);
    let mut intersection = 0u32;
    let mut union = 0u32;
    for &logit in logits {
        intersection += u32::from(logit > high);
        union += u32::from(logit > low);
    }
    if union == 0 {
        0.0
    } else {
        intersection as f32 / union as f32
    }
}

/// The pixels of a `width x height` plane where `inside(index)` holds, as a mask; `None` when
/// none does.
pub fn mask_from_plane(
    width: u32,
    height: u32,
    inside: impl Fn(usize) -> bool,
    score: f32,
    level: u8,
) -> Option<Mask> {
    let (w, h) = (width as usize, height as usize);
    let (mut x0, mut y0, mut x1, mut y1) = (usize::MAX, usize::MAX, 0usize, 0usize);
    for y in 0..h {
        for x in 0..w {
            if inside(y * w + x) {
                x0 = x0.min(x);
                x1 = x1.max(x + 1);
                y0 = y0.min(y);
                y1 = y1.max(y + 1);
            }
        }
    }
    if x0 == usize::MAX {
        return None;
    }
    let box_width = x1 - x0;
    let mut bits = vec![0u8; (box_width * (y1 - y0)).div_ceil(8)];
    let mut area = 0u32;
    for y in y0..y1 {
        for x in x0..x1 {
            if inside(y * w + x) {
                let bit = (y - y0) * box_width + (x - x0);
                bits[bit / 8] |= 1 << (bit % 8);
                area += 1;
            }
        }
    }
    Some(Mask {
        bbox: BBox2 {
            x0: x0 as u32,
            y0: y0 as u32,
            x1: x1 as u32,
            y1: y1 as u32,
        },
        bits,
        area,
        score,
        level,
        stability: None,
    })
}

/// The mask of the logits above `mask_threshold` (SAM's `masks > mask_threshold`).
pub fn binarize(
    logits: &[f32],
    width: u32,
    height: u32,
    mask_threshold: f32,
    score: f32,
    level: u8,
) -> Option<Mask> {
    mask_from_plane(width, height, |i| logits[i] > mask_threshold, score, level)
}

/// What one pass over a plane of mask logits finds: the pixel counts above the three
/// thresholds of SAM's filters and the box of the mask (`> mask_threshold`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PlaneStats {
    /// `#(l > t + o)`.
    pub above_high: u32,
    /// `#(l > t - o)`.
    pub above_low: u32,
    /// `#(l > t)`: the mask's area.
    pub area: u32,
    /// The mask's box; `None` when the mask is empty.
    pub bbox: Option<BBox2>,
}

impl PlaneStats {
    /// SAM's stability score, as [`stability_score`] computes it.
    pub fn stability(&self) -> f32 {
        if self.above_low == 0 {
            0.0
        } else {
            self.above_high as f32 / self.above_low as f32
        }
    }
}

/// The counts and box of [`PlaneStats`] in one pass, row by row (three branch-free counts a
/// row, then the row's first and last mask pixel only where the row has any), so the
/// generator's cost outside the network stays a small share of the decoder's.
pub fn plane_stats(logits: &[f32], width: u32, mask_threshold: f32, offset: f32) -> PlaneStats {
    let (high, low) = (mask_threshold + offset, mask_threshold - offset);
    let mut stats = PlaneStats {
        above_high: 0,
        above_low: 0,
        area: 0,
        bbox: None,
    };
    let w = (width as usize).max(1);
    for (y, row) in logits.chunks_exact(w).enumerate() {
        let (mut h, mut m, mut l) = (0u32, 0u32, 0u32);
        for &logit in row {
            h += u32::from(logit > high);
            m += u32::from(logit > mask_threshold);
            l += u32::from(logit > low);
        }
        stats.above_high += h;
        stats.above_low += l;
        stats.area += m;
        if m == 0 {
            continue;
        }
        let first = row.iter().position(|&v| v > mask_threshold).unwrap_or(0) as u32;
        let last = row.iter().rposition(|&v| v > mask_threshold).unwrap_or(0) as u32;
        let y = y as u32;
        stats.bbox = Some(match stats.bbox {
            None => BBox2 {
                x0: first,
                y0: y,
                x1: last + 1,
                y1: y + 1,
            },
            Some(b) => BBox2 {
                x0: b.x0.min(first),
                y0: b.y0,
                x1: b.x1.max(last + 1),
                y1: y + 1,
            },
        });
    }
    stats
}

/// The mask `logits > mask_threshold` whose box and area `stats` already hold (from
/// [`plane_stats`] on the same plane): only the box is read. Equals [`binarize`].
pub fn binarize_in_box(
    logits: &[f32],
    width: u32,
    stats: &PlaneStats,
    mask_threshold: f32,
    score: f32,
    level: u8,
) -> Option<Mask> {
    let bbox = stats.bbox?;
    let (w, box_width) = (width as usize, bbox.width() as usize);
    let mut bits = vec![0u8; (box_width * bbox.height() as usize).div_ceil(8)];
    let mut bit = 0usize;
    for y in bbox.y0 as usize..bbox.y1 as usize {
        let row = &logits[y * w + bbox.x0 as usize..y * w + bbox.x1 as usize];
        for &logit in row {
            if logit > mask_threshold {
                bits[bit / 8] |= 1 << (bit % 8);
            }
            bit += 1;
        }
    }
    Some(Mask {
        bbox,
        bits,
        area: stats.area,
        score,
        level,
        stability: None,
    })
}

/// IoU of two mask boxes as SAM's NMS (torchvision `box_iou`) computes it: SAM's boxes hold
/// the last pixel inside (`x1 - 1` here), and area is `(x_max - x_min) * (y_max - y_min)`, so a
/// one-pixel-wide box has area 0. Boxes of zero union have IoU 0.
pub fn sam_box_iou(a: &BBox2, b: &BBox2) -> f32 {
    let corners = |bbox: &BBox2| {
        [
            bbox.x0 as f32,
            bbox.y0 as f32,
            bbox.x1.saturating_sub(1) as f32,
            bbox.y1.saturating_sub(1) as f32,
        ]
    };
    let (a, b) = (corners(a), corners(b));
    let area = |c: &[f32; 4]| (c[2] - c[0]) * (c[3] - c[1]);
    let overlap_w = (a[2].min(b[2]) - a[0].max(b[0])).max(0.0);
    let overlap_h = (a[3].min(b[3]) - a[1].max(b[1])).max(0.0);
    let intersection = overlap_w * overlap_h;
    let union = area(&a) + area(&b) - intersection;
    if union <= 0.0 {
        0.0
    } else {
        intersection / union
    }
}

/// Greedy box NMS: indices of the boxes kept, highest score first (ties in input order); a
/// box is dropped when its IoU with a kept one exceeds `iou_threshold` (torchvision's rule).
pub fn box_nms(boxes: &[BBox2], scores: &[f32], iou_threshold: f32) -> Vec<usize> {
    let mut order: Vec<usize> = (0..boxes.len().min(scores.len())).collect();
    order.sort_by(|&a, &b| scores[b].total_cmp(&scores[a]));
    let mut kept: Vec<usize> = Vec::new();
    for candidate in order {
        if kept
            .iter()
            .all(|&k| sam_box_iou(&boxes[k], &boxes[candidate]) <= iou_threshold)
        {
            kept.push(candidate);
        }
    }
    kept
}

/// Which connected parts of a mask SAM's clean-up removes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum RegionMode {
    /// Fill holes (connected parts of the complement) smaller than the area.
    Holes,
    /// Drop islands smaller than the area, keeping the largest when all are smaller.
    Islands,
}

/// SAM's `remove_small_regions` on a full `width x height` frame: 8-connected components of
/// the mask (islands) or of its complement (holes); returns the new mask and whether it
/// changed.
pub fn remove_small_regions(
    mask: &Mask,
    width: u32,
    height: u32,
    min_area: u32,
    mode: RegionMode,
) -> (Mask, bool) {
    let (w, h) = (width as usize, height as usize);
    let mut inside = vec![false; w * h];
    for (x, y) in mask.pixels() {
        if (x as usize) < w && (y as usize) < h {
            inside[y as usize * w + x as usize] = true;
        }
    }
    // Components of the working set: the mask for islands, its complement for holes.
    let working: Vec<bool> = match mode {
        RegionMode::Islands => inside.clone(),
        RegionMode::Holes => inside.iter().map(|&i| !i).collect(),
    };
    let (labels, sizes) = components_8(&working, w, h);
    let small: Vec<bool> = sizes.iter().map(|&s| s < min_area as usize).collect();
    if !small.contains(&true) {
        return (mask.clone(), false);
    }
    let keep_label: Vec<bool> = match mode {
        // Pixels of the mask stay; small holes join it.
        RegionMode::Holes => small.clone(),
        RegionMode::Islands => {
            let mut keep: Vec<bool> = small.iter().map(|&s| !s).collect();
            if !keep.contains(&true) {
                let largest = (0..sizes.len()).max_by_key(|&l| (sizes[l], usize::MAX - l));
                if let Some(largest) = largest {
                    keep[largest] = true;
                }
            }
            keep
        }
    };
    let new_inside = |i: usize| match labels[i] {
        None => mode == RegionMode::Holes,
        Some(label) => keep_label[label],
    };
    let cleaned = mask_from_plane(width, height, new_inside, mask.score, mask.level);
    match cleaned {
        Some(cleaned) => (
            Mask {
                stability: mask.stability,
                ..cleaned
            },
            true,
        ),
        None => (mask.clone(), false),
    }
}

/// 8-connected components of the `true` cells: a label per cell (`None` outside) and the size
/// of each label, labels numbered in row-major order of their first cell.
fn components_8(cells: &[bool], width: usize, height: usize) -> (Vec<Option<usize>>, Vec<usize>) {
    let mut labels: Vec<Option<usize>> = vec![None; cells.len()];
    let mut sizes = Vec::new();
    let mut queue = VecDeque::new();
    for start in 0..cells.len() {
        if !cells[start] || labels[start].is_some() {
            continue;
        }
        let label = sizes.len();
        sizes.push(0usize);
        labels[start] = Some(label);
        queue.push_back(start);
        while let Some(cell) = queue.pop_front() {
            sizes[label] += 1;
            let (x, y) = ((cell % width) as i64, (cell / width) as i64);
            for dy in -1..=1i64 {
                for dx in -1..=1i64 {
                    let (nx, ny) = (x + dx, y + dy);
                    if nx < 0 || ny < 0 || nx >= width as i64 || ny >= height as i64 {
                        continue;
                    }
                    let next = ny as usize * width + nx as usize;
                    if cells[next] && labels[next].is_none() {
                        labels[next] = Some(label);
                        queue.push_back(next);
                    }
                }
            }
        }
    }
    (labels, sizes)
}

/// SAM's `postprocess_small_regions`: holes then islands below `min_area` are removed from
/// every mask; then NMS again, preferring masks the clean-up left unchanged (score 1 against
/// 0), so a cleaned copy never displaces an original.
pub fn postprocess_small_regions(
    masks: Vec<Mask>,
    width: u32,
    height: u32,
    min_area: u32,
    nms_threshold: f32,
) -> Vec<Mask> {
    if min_area == 0 || masks.is_empty() {
        return masks;
    }
    let mut cleaned = Vec::with_capacity(masks.len());
    let mut unchanged = Vec::with_capacity(masks.len());
    for mask in &masks {
        let (no_holes, filled) =
            remove_small_regions(mask, width, height, min_area, RegionMode::Holes);
        let (no_islands, dropped) =
            remove_small_regions(&no_holes, width, height, min_area, RegionMode::Islands);
        unchanged.push(if filled || dropped { 0.0 } else { 1.0 });
        cleaned.push(no_islands);
    }
    let boxes: Vec<BBox2> = cleaned.iter().map(|m| m.bbox).collect();
    let kept = box_nms(&boxes, &unchanged, nms_threshold);
    let mut slots: Vec<Option<Mask>> = cleaned.into_iter().map(Some).collect();
    kept.into_iter().filter_map(|i| slots[i].take()).collect()
}

/// `|a ∩ b|`, counted over the overlap of the two boxes.
pub fn intersection_area(a: &Mask, b: &Mask) -> u32 {
    let x0 = a.bbox.x0.max(b.bbox.x0);
    let y0 = a.bbox.y0.max(b.bbox.y0);
    let x1 = a.bbox.x1.min(b.bbox.x1);
    let y1 = a.bbox.y1.min(b.bbox.y1);
    let mut count = 0;
    for y in y0..y1 {
        for x in x0..x1 {
            count += u32::from(a.contains(x, y) && b.contains(x, y));
        }
    }
    count
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rect(x0: u32, y0: u32, x1: u32, y1: u32, score: f32) -> Mask {
        let pixels: Vec<(u32, u32)> = (y0..y1)
            .flat_map(|y| (x0..x1).map(move |x| (x, y)))
            .collect();
        Mask::from_pixels(&pixels, score, 0).expect("non-empty rectangle")
    }

    #[test]
    fn grid_points_are_cell_centres_scaled_to_the_frame() {
        // n = 2: centres 0.25 and 0.75; frame 8 x 4.
        assert_eq!(
            point_grid(2, 8, 4),
            vec![[2.0, 1.0], [6.0, 1.0], [2.0, 3.0], [6.0, 3.0]]
        );
        assert_eq!(point_grid(1, 10, 6), vec![[5.0, 3.0]]);
        assert_eq!(point_grid(32, 100, 100).len(), 1024);
    }

    #[test]
    fn stability_is_the_ratio_of_the_two_offset_thresholds() {
        // > 1: 3.0, 1.5 (2); > -1: those and 0.5, -0.5 (4) -> 2 / 4.
        let logits = [3.0, 1.5, 0.5, -0.5, -1.0, -4.0];
        assert_eq!(stability_score(&logits, 0.0, 1.0), 0.5);
        // Exactly at t + o is not above it: > 1.5 only 3.0; > -1.5: 5 values.
        assert_eq!(stability_score(&logits, 0.0, 1.5), 0.2);
        assert_eq!(stability_score(&[-5.0, -6.0], 0.0, 1.0), 0.0);
    }

    #[test]
    fn binarize_keeps_logits_strictly_above_the_threshold() {
        // 4 x 2 plane; pixels (1,0), (2,1) above 0; (3,0) is exactly 0.
        let logits = [-1.0, 2.0, -3.0, 0.0, -1.0, -1.0, 0.5, -2.0];
        let mask = binarize(&logits, 4, 2, 0.0, 0.9, 1).expect("two pixels");
        assert_eq!(
            mask.bbox,
            BBox2 {
                x0: 1,
                y0: 0,
                x1: 3,
                y1: 2
            }
        );
        assert_eq!(mask.area, 2);
        assert_eq!(mask.pixels().collect::<Vec<_>>(), vec![(1, 0), (2, 1)]);
        assert_eq!((mask.score, mask.level), (0.9, 1));
        assert!(binarize(&[-1.0; 8], 4, 2, 0.0, 1.0, 0).is_none());
    }

    #[test]
    fn plane_stats_counts_and_boxes_as_the_separate_passes_do() {
        // 4 x 3 plane by hand: > 1: 3.0, 1.5 (2); > 0: those and 0.5 (3), > -1: and -0.5 (4).
        // Mask pixels (x, y): (1,0) 3.0, (3,1) 1.5, (0,2) 0.5 -> box [0,0,4,3).
        let logits = [
            -2.0, 3.0, -1.0, -4.0, //
            -1.0, -3.0, -0.5, 1.5, //
            0.5, -1.0, -1.0, -1.0,
        ];
        let stats = plane_stats(&logits, 4, 0.0, 1.0);
        assert_eq!((stats.above_high, stats.area, stats.above_low), (2, 3, 4));
        assert_eq!(stats.stability(), 0.5);
        assert_eq!(stats.stability(), stability_score(&logits, 0.0, 1.0));
        assert_eq!(
            stats.bbox,
            Some(BBox2 {
                x0: 0,
                y0: 0,
                x1: 4,
                y1: 3
            })
        );
        let fast = binarize_in_box(&logits, 4, &stats, 0.0, 0.9, 2);
        assert_eq!(fast, binarize(&logits, 4, 3, 0.0, 0.9, 2));
        assert_eq!(plane_stats(&[-1.0; 6], 3, 0.0, 1.0).bbox, None);
        assert_eq!(plane_stats(&[-1.0; 6], 3, 0.0, 1.0).stability(), 0.0);
    }

    #[test]
    fn binarize_in_box_equals_binarize_on_pseudo_random_planes() {
        let (w, h) = (37u32, 23u32);
        let mut state = 12345u64;
        for round in 0..20 {
            let threshold = (round % 5) as f32 * 0.3;
            let logits: Vec<f32> = (0..w * h)
                .map(|_| {
                    state = state
                        .wrapping_mul(6364136223846793005)
                        .wrapping_add(1442695040888963407);
                    ((state >> 33) as f32 / (1u64 << 31) as f32) * 4.0 - 3.0
                })
                .collect();
            let stats = plane_stats(&logits, w, threshold, 1.0);
            assert_eq!(stats.stability(), stability_score(&logits, threshold, 1.0));
            assert_eq!(
                binarize_in_box(&logits, w, &stats, threshold, 0.5, 0),
                binarize(&logits, w, h, threshold, 0.5, 0)
            );
        }
    }

    #[test]
    fn box_iou_uses_sams_inclusive_maxima() {
        let a = rect(0, 0, 11, 11, 1.0).bbox; // SAM box [0,0,10,10], area 100
        let b = rect(5, 0, 16, 11, 1.0).bbox; // [5,0,15,10], area 100, overlap 5 x 10
        assert!((sam_box_iou(&a, &b) - 50.0 / 150.0).abs() < 1e-6);
        assert_eq!(sam_box_iou(&a, &a), 1.0);
        // One-pixel-wide boxes have area 0 in SAM's convention.
        let line = rect(3, 0, 4, 11, 1.0).bbox;
        assert_eq!(sam_box_iou(&line, &line), 0.0);
    }

    #[test]
    fn nms_keeps_the_best_of_each_overlapping_group() {
        let boxes = [
            rect(0, 0, 11, 11, 0.0).bbox,   // 0: score 0.8
            rect(1, 0, 12, 11, 0.0).bbox,   // 1: IoU with 0 = 90/110 > 0.7, score 0.9
            rect(5, 0, 16, 11, 0.0).bbox,   // 2: IoU with 1 = 60/140, with 0 = 50/150
            rect(40, 40, 51, 51, 0.0).bbox, // 3: alone
        ];
        let scores = [0.8, 0.9, 0.7, 0.95];
        assert_eq!(box_nms(&boxes, &scores, 0.7), vec![3, 1, 2]);
        // A threshold below 60/140 also removes 2.
        assert_eq!(box_nms(&boxes, &scores, 0.4), vec![3, 1]);
    }

    #[test]
    fn small_holes_are_filled_and_small_islands_dropped() {
        // 10 x 10 frame: a 6 x 6 square at (1,1) with a one-pixel hole at (3,3), and a
        // 2-pixel island at (8,8)-(9,8).
        let mut pixels: Vec<(u32, u32)> = (1..7)
            .flat_map(|y| (1..7).map(move |x| (x, y)))
            .filter(|&p| p != (3, 3))
            .collect();
        pixels.extend([(8, 8), (9, 8)]);
        let mask = Mask::from_pixels(&pixels, 0.9, 0).expect("pixels");
        assert_eq!(mask.area, 37);

        let (filled, changed) = remove_small_regions(&mask, 10, 10, 3, RegionMode::Holes);
        assert!(changed);
        assert_eq!(filled.area, 38);
        assert!(filled.contains(3, 3));

        let (no_island, changed) = remove_small_regions(&filled, 10, 10, 3, RegionMode::Islands);
        assert!(changed);
        assert_eq!(no_island.area, 36);
        assert_eq!(no_island.bbox, rect(1, 1, 7, 7, 0.0).bbox);

        // Area 2: the island has 2 pixels, not fewer, so it stays; the hole (1) is filled.
        let (_, changed) = remove_small_regions(&filled, 10, 10, 2, RegionMode::Islands);
        assert!(!changed);
        // When every island is small, the largest stays.
        let (largest, changed) = remove_small_regions(&filled, 10, 10, 100, RegionMode::Islands);
        assert!(changed);
        assert_eq!(largest.area, 36);
    }

    #[test]
    fn cleanup_prefers_unchanged_masks_in_nms() {
        // A clean 5x5 square (unchanged) and the same square plus a far 1-pixel island
        // (changed by the clean-up into the same square): NMS keeps the unchanged one first.
        let clean = rect(0, 0, 5, 5, 0.9);
        let mut pixels: Vec<(u32, u32)> = clean.pixels().collect();
        pixels.push((9, 9));
        let noisy = Mask::from_pixels(&pixels, 0.95, 0).expect("pixels");
        let kept = postprocess_small_regions(vec![noisy, clean.clone()], 10, 10, 2, 0.7);
        assert_eq!(kept, vec![clean]);
    }

    #[test]
    fn intersection_counts_shared_pixels() {
        let a = rect(0, 0, 4, 4, 1.0);
        let b = rect(2, 1, 6, 3, 1.0);
        assert_eq!(intersection_area(&a, &b), 4);
        assert_eq!(intersection_area(&a, &rect(10, 10, 12, 12, 1.0)), 0);
    }
}
