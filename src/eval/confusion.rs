//! The semantic-segmentation metrics of a confusion matrix (ConceptGraphs protocol).

use serde::Serialize;
use std::collections::BTreeMap;

/// Rows are ground-truth classes, columns predictions; only the classes of the ground truth
/// have rows and columns (predictions of other classes count in their row only).
#[derive(Clone, Debug)]
pub struct Confusion {
    pub classes: Vec<String>,
    pub counts: Vec<Vec<u64>>,
    /// Points per ground-truth class, including predictions outside the class list.
    pub row_totals: Vec<u64>,
}

#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ClassScores {
    pub acc: f64,
    pub iou: f64,
    pub points: u64,
}

#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct SemsegScores {
    #[serde(rename = "mAcc")]
    pub m_acc: f64,
    #[serde(rename = "mIoU")]
    pub m_iou: f64,
    #[serde(rename = "fmIoU")]
    pub fm_iou: f64,
    pub per_class: BTreeMap<String, ClassScores>,
}

impl Confusion {
    pub fn new(classes: Vec<String>) -> Self {
        let n = classes.len();
        Self {
            classes,
            counts: vec![vec![0; n]; n],
            row_totals: vec![0; n],
        }
    }

    /// Adds one point of ground-truth class `truth` predicted as `predicted` (`None`: a label
    /// outside the class list, or no label).
    pub fn add(&mut self, truth: usize, predicted: Option<usize>) {
        self.row_totals[truth] += 1;
        if let Some(p) = predicted {
            self.counts[truth][p] += 1;
        }
    }

    /// mAcc = mean_c C_cc / row_c; IoU_c = C_cc / (row_c + col_c - C_cc); mIoU = mean IoU_c;
    /// fmIoU = sum_c (row_c / N) IoU_c; over classes with at least one ground-truth point.
    pub fn scores(&self) -> SemsegScores {
        let n = self.classes.len();
        let total: u64 = self.row_totals.iter().sum();
        let mut per_class = BTreeMap::new();
        let (mut acc_sum, mut iou_sum, mut fm, mut present) = (0.0, 0.0, 0.0, 0usize);
        for c in 0..n {
            let row = self.row_totals[c];
            if row == 0 {
                continue;
            }
            let column: u64 = (0..n).map(|r| self.counts[r][c]).sum();
            let hit = self.counts[c][c];
            let acc = hit as f64 / row as f64;
            let iou = hit as f64 / (row + column - hit) as f64;
            acc_sum += acc;
            iou_sum += iou;
            fm += row as f64 / total as f64 * iou;
            present += 1;
            per_class.insert(
                self.classes[c].clone(),
                ClassScores {
                    acc,
                    iou,
                    points: row,
                },
            );
        }
        let mean = |sum: f64| {
            if present == 0 {
                0.0
            } else {
                sum / present as f64
            }
        };
        SemsegScores {
            m_acc: mean(acc_sum),
            m_iou: mean(iou_sum),
            fm_iou: fm,
            per_class,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_three_class_matrix_worked_out_by_hand() {
        // Rows (truth) x columns (prediction):
        //          chair table floor
        //   chair    8     2     0     (row 10)
        //   table    1     5     4     (row 10)
        //   floor    0     0    20     (row 20), N = 40
        // Column sums: chair 9, table 7, floor 24.
        // acc: 0.8, 0.5, 1.0 -> mAcc = 2.3 / 3 = 0.766667
        // IoU: chair 8 / (10 + 9 - 8) = 8/11; table 5 / (10 + 7 - 5) = 5/12;
        //      floor 20 / (20 + 24 - 20) = 20/24.
        // mIoU = (0.727273 + 0.416667 + 0.833333) / 3 = 0.659091
        // fmIoU = 0.25 * 0.727273 + 0.25 * 0.416667 + 0.5 * 0.833333 = 0.702652
        let mut confusion = Confusion::new(vec!["chair".into(), "table".into(), "floor".into()]);
        let cells = [[8, 2, 0], [1, 5, 4], [0, 0, 20]];
        for (truth, row) in cells.iter().enumerate() {
            for (predicted, &count) in row.iter().enumerate() {
                for _ in 0..count {
                    confusion.add(truth, Some(predicted));
                }
            }
        }
        let scores = confusion.scores();
        assert!((scores.m_acc - 0.766_666_7).abs() < 1e-6, "{scores:?}");
        assert!((scores.m_iou - 0.659_090_9).abs() < 1e-6, "{scores:?}");
        assert!((scores.fm_iou - 0.702_651_5).abs() < 1e-6, "{scores:?}");
        assert!((scores.per_class["table"].iou - 5.0 / 12.0).abs() < 1e-12);
    }

    #[test]
    fn unknown_predictions_lower_recall_only() {
        let mut confusion = Confusion::new(vec!["a".into(), "b".into()]);
        confusion.add(0, Some(0));
        confusion.add(0, None);
        confusion.add(1, Some(1));
        let scores = confusion.scores();
        assert_eq!(scores.per_class["a"].acc, 0.5);
        assert_eq!(scores.per_class["a"].iou, 0.5);
        assert_eq!(scores.per_class["b"].iou, 1.0);
    }
}
