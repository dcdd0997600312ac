//! The paper's progressive multi-granularity filter (CORE-3D, section "Mask Generation"): at
//! each granularity level k, coarse to fine, keep the candidates whose certainty exceeds
//! tau_cer, then keep a candidate m only if `max over m' kept at earlier levels of
//! |m ∩ m'| / |m| < tau_k`. Masks of the same level never suppress each other here (the
//! within-level de-duplication is SAM's box NMS, applied before). While no mask has been kept
//! at an earlier level the maximum is over nothing and the overlap test does not apply, so
//! the first level's tau (or a tau_k after empty levels) of 0 does not empty a level. Here a
//! level is its position in the list given (0 = the first, coarsest); the generators number
//! them as the paper does (1..6) and keep that number in each mask.

use super::amg::intersection_area;
use core3d_api::{Mask, ParamProblem};

/// The certainty test of tau_cer and of SAM's `pred_iou_thresh` (`iou_preds > thresh`),
/// applied only when the threshold is above 0; NaN never passes an applied test.
pub fn passes_certainty(score: f32, threshold: f32) -> bool {
    threshold <= 0.0 || score > threshold
}

/// Problems of a tau_k list: each in [0, 1], and none but the first 0 (a later tau_k of 0
/// would drop every mask of its level once anything is kept earlier).
pub fn check_overlap_thresholds(taus: &[f64]) -> Vec<ParamProblem> {
    let mut problems = Vec::new();
    if taus.iter().any(|tau| !(0.0..=1.0).contains(tau)) {
        problems.push(ParamProblem::new(
            "overlap_thresholds",
            "every tau_k must lie in [0, 1]",
        ));
    }
    if let Some(later) = taus.iter().skip(1).position(|&tau| tau == 0.0) {
        problems.push(ParamProblem::new(
            "overlap_thresholds",
            format!(
                "overlap_thresholds[{}] is 0: no mask overlaps less than nothing, so that level \
                 would always be empty; leave the level out instead",
                later + 1
            ),
        ));
    }
    problems
}

/// The masks kept, in the order they were kept: level by level, each level in its input order.
/// `levels[k]` holds level k's candidates; `overlap_thresholds[k]` is tau_k (levels without a
/// threshold keep nothing). A mask's `score` is its certainty.
pub fn progressive_filter(
    levels: Vec<Vec<Mask>>,
    certainty_threshold: f32,
    overlap_thresholds: &[f32],
) -> Vec<Mask> {
    let mut kept: Vec<Mask> = Vec::new();
    for (level, candidates) in levels.into_iter().enumerate() {
        let Some(&tau) = overlap_thresholds.get(level) else {
            continue;
        };
        let earlier = kept.len();
        for mask in candidates {
            if mask.area == 0 || !passes_certainty(mask.score, certainty_threshold) {
                continue;
            }
            if earlier == 0 || max_overlap_fraction(&mask, &kept[..earlier]) < tau {
                kept.push(mask);
            }
        }
    }
    kept
}

/// `max over m' of |m ∩ m'| / |m|`, 0 when `others` is empty.
pub fn max_overlap_fraction(mask: &Mask, others: &[Mask]) -> f32 {
    others
        .iter()
        .filter(|other| boxes_overlap(mask, other))
        .map(|other| intersection_area(mask, other) as f32 / mask.area as f32)
        .fold(0.0, f32::max)
}

fn boxes_overlap(a: &Mask, b: &Mask) -> bool {
    a.bbox.x0 < b.bbox.x1 && b.bbox.x0 < a.bbox.x1 && a.bbox.y0 < b.bbox.y1 && b.bbox.y0 < a.bbox.y1
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rect(x0: u32, y0: u32, x1: u32, y1: u32, score: f32, level: u8) -> Mask {
        let pixels: Vec<(u32, u32)> = (y0..y1)
            .flat_map(|y| (x0..x1).map(move |x| (x, y)))
            .collect();
        Mask::from_pixels(&pixels, score, level).expect("non-empty rectangle")
    }

    #[test]
    fn overlap_is_measured_against_the_new_mask_area() {
        let big = rect(0, 0, 10, 10, 1.0, 0);
        // 4 x 4 with 2 x 4 inside big: 8 / 16.
        let straddling = rect(8, 0, 12, 4, 1.0, 1);
        assert_eq!(
            max_overlap_fraction(&straddling, std::slice::from_ref(&big)),
            0.5
        );
        // Fully inside: 1, whatever big's size.
        assert_eq!(max_overlap_fraction(&rect(2, 2, 4, 4, 1.0, 1), &[big]), 1.0);
        assert_eq!(max_overlap_fraction(&straddling, &[]), 0.0);
    }

    #[test]
    fn three_levels_by_hand() {
        // Level 0: a 10x10 object A and an uncertain mask (score 0.5, dropped by tau_cer 0.8).
        // Level 1: a part inside A (overlap 1.0, dropped at tau_1 = 0.5), a mask straddling A's
        //          edge (overlap 8/16 = 0.5, not < 0.5: dropped), and a new object B.
        // Level 2: a sub-part of B (overlap 1.0 >= 0.9: dropped), a mask 6/16 inside A
        //          (0.375 < 0.9: kept), one with 12/16 = 0.75 over A (kept at 0.9), and
        //          two overlapping new ones (same level: both kept).
        let a = rect(0, 0, 10, 10, 0.95, 0);
        let b = rect(30, 30, 36, 36, 0.9, 1);
        let levels = vec![
            vec![a.clone(), rect(50, 0, 60, 10, 0.5, 0)],
            vec![
                rect(2, 2, 6, 6, 0.99, 1),
                rect(8, 0, 12, 4, 0.99, 1),
                b.clone(),
            ],
            vec![
                rect(31, 31, 33, 33, 0.9, 2),
                rect(9, 20, 13, 24, 0.9, 2), // no overlap with A (y >= 20)
                rect(7, 0, 11, 4, 0.9, 2),   // 3 x 4 of 4 x 4 inside A: 0.75
                rect(8, 6, 12, 10, 0.9, 2),  // 2 x 4 = 8 of 16: 0.5
                rect(70, 70, 74, 74, 0.9, 2),
                rect(72, 72, 76, 76, 0.9, 2),
            ],
        ];
        let kept = progressive_filter(levels, 0.8, &[0.3, 0.5, 0.9]);
        let boxes: Vec<[u32; 4]> = kept
            .iter()
            .map(|m| [m.bbox.x0, m.bbox.y0, m.bbox.x1, m.bbox.y1])
            .collect();
        assert_eq!(
            boxes,
            vec![
                [0, 0, 10, 10],
                [30, 30, 36, 36],
                [9, 20, 13, 24],
                [7, 0, 11, 4],
                [8, 6, 12, 10],
                [70, 70, 74, 74],
                [72, 72, 76, 76],
            ]
        );
        assert_eq!(
            kept.iter().map(|m| m.level).collect::<Vec<_>>(),
            vec![0, 1, 2, 2, 2, 2, 2]
        );
        // A stricter tau_2 = 0.6 drops the 0.75 one, keeps the 0.5 one.
        let kept = progressive_filter(
            vec![
                vec![a.clone()],
                vec![],
                vec![rect(7, 0, 11, 4, 0.9, 2), rect(8, 6, 12, 10, 0.9, 2)],
            ],
            0.8,
            &[0.3, 0.5, 0.6],
        );
        assert_eq!(kept.len(), 2);
        assert_eq!(kept[1].bbox.x0, 8);
    }

    #[test]
    fn certainty_must_exceed_the_threshold() {
        let at = rect(0, 0, 2, 2, 0.8, 0);
        let above = rect(5, 5, 7, 7, 0.81, 0);
        let kept = progressive_filter(vec![vec![at, above.clone()]], 0.8, &[1.0]);
        assert_eq!(kept, vec![above]);
    }

    #[test]
    fn a_certainty_threshold_of_zero_or_less_keeps_every_score() {
        // As the candidate filter: threshold <= 0 is no filter, so scores 0 and -0.5 stay.
        let zero = rect(0, 0, 2, 2, 0.0, 0);
        let negative = rect(5, 5, 7, 7, -0.5, 0);
        let both = vec![zero, negative];
        assert_eq!(progressive_filter(vec![both.clone()], 0.0, &[1.0]), both);
        assert_eq!(progressive_filter(vec![both.clone()], -1.0, &[1.0]), both);
        assert!(passes_certainty(0.5, 0.0) && !passes_certainty(f32::NAN, 0.1));
    }

    #[test]
    fn a_first_tau_of_zero_keeps_the_first_level() {
        // Nothing is kept before level 0, so tau_0 = 0 cannot drop it; level 1's x 10..12
        // overlaps nothing (0 < 0.5, kept), its x 0..2 lies inside A (1 >= 0.5, dropped).
        let a = rect(0, 0, 4, 4, 0.9, 0);
        let inside = rect(0, 0, 2, 2, 0.9, 1);
        let apart = rect(10, 10, 12, 12, 0.9, 1);
        let kept = progressive_filter(
            vec![vec![a.clone()], vec![inside, apart.clone()]],
            0.5,
            &[0.0, 0.5],
        );
        assert_eq!(kept, vec![a, apart]);
        // Level 0 empty: level 1 has nothing earlier either, so its tau does not apply.
        let lone = rect(0, 0, 2, 2, 0.9, 1);
        assert_eq!(
            progressive_filter(vec![vec![], vec![lone.clone()]], 0.5, &[0.3, 0.0]),
            vec![lone]
        );
    }

    #[test]
    fn a_later_tau_of_zero_is_a_param_problem() {
        assert!(check_overlap_thresholds(&[0.0, 0.5, 0.7]).is_empty());
        let problems = check_overlap_thresholds(&[0.3, 0.5, 0.0]);
        assert_eq!(problems.len(), 1);
        assert!(
            problems[0].message.contains("overlap_thresholds[2]"),
            "{:?}",
            problems[0]
        );
        assert_eq!(check_overlap_thresholds(&[0.3, 1.5]).len(), 1);
    }

    #[test]
    fn one_level_is_the_single_granularity_mode() {
        // Overlapping masks of one level are all kept: nothing earlier to compare with.
        let masks = vec![rect(0, 0, 4, 4, 0.9, 0), rect(1, 1, 3, 3, 0.9, 0)];
        assert_eq!(progressive_filter(vec![masks.clone()], 0.5, &[0.1]), masks);
    }
}
