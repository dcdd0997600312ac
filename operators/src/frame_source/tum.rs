//! TUM RGB-D: `rgb.txt` and `depth.txt` (`timestamp path` lines), `groundtruth.txt`
//! (`timestamp tx ty tz qx qy qz qw`), depth in 1/5000 m. Colour and depth, then the pair and
//! the ground truth, are matched as TUM's `associate.py` does: every pair of timestamps closer
//! than `MAX_DIFFERENCE_S`, taken greedily closest first, each timestamp used once, in colour
//! time order. Frames without a ground-truth pose are left out (as `associate.py` leaves them).
//! A frame's timestamp is its colour image's TUM stamp (the first column of `associate.py`'s
//! output), so recordings and logs of a TUM run carry TUM's own times.
//!
//! TUM publishes no intrinsics file; they come from the sequence name (`freiburg1/2/3`, the
//! calibrated values of TUM's file-format page) or the ROS default for others.

use super::dataset::{FrameFiles, Layout, PoseSource};
use super::files;
use core3d_api::{Intrinsics, OperatorError};
use nalgebra::{Quaternion, UnitQuaternion};
use std::path::Path;

/// `associate.py`'s default `--max_difference`.
pub const MAX_DIFFERENCE_S: f64 = 0.02;

/// The timestamps of `first` and `second` matched as `associate.py` does: (index in first,
/// index in second), sorted by the first's time.
pub fn associate(first: &[f64], second: &[f64], max_difference: f64) -> Vec<(usize, usize)> {
    let mut candidates: Vec<(f64, usize, usize)> = Vec::new();
    for (i, a) in first.iter().enumerate() {
        for (j, b) in second.iter().enumerate() {
            let difference = (a - b).abs();
            if difference < max_difference {
                candidates.push((difference, i, j));
            }
        }
    }
    candidates.sort_by(|x, y| x.0.total_cmp(&y.0).then(x.1.cmp(&y.1)).then(x.2.cmp(&y.2)));
    let (mut used_first, mut used_second) = (vec![false; first.len()], vec![false; second.len()]);
    let mut matches = Vec::new();
    for (_, i, j) in candidates {
        if !used_first[i] && !used_second[j] {
            used_first[i] = true;
            used_second[j] = true;
            matches.push((i, j));
        }
    }
    matches.sort_by(|x, y| first[x.0].total_cmp(&first[y.0]));
    matches
}

/// The non-comment lines of a TUM list, split into numbers-or-words.
fn read_list(path: &Path) -> Result<Vec<(f64, Vec<String>)>, OperatorError> {
    let text = files::read_text(path)?;
    let mut entries = Vec::new();
    for (number, line) in text.lines().enumerate() {
        let line = line.trim();
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        let mut fields = line.split_whitespace();
        let stamp = fields
            .next()
            .and_then(|t| t.parse::<f64>().ok())
            .ok_or_else(|| {
                OperatorError::file(
                    path,
                    format!("line {}: expected a timestamp first", number + 1),
                )
            })?;
        entries.push((stamp, fields.map(str::to_string).collect()));
    }
    Ok(entries)
}

fn intrinsics_for(root: &Path) -> Intrinsics {
    let name = root.to_string_lossy().to_ascii_lowercase();
    let (fx, fy, cx, cy) = if name.contains("freiburg1") {
        (517.3, 516.5, 318.6, 255.3)
    } else if name.contains("freiburg2") {
        (520.9, 521.0, 325.1, 249.7)
    } else if name.contains("freiburg3") {
        (535.4, 539.2, 320.1, 247.6)
    } else {
        tracing::warn!("{}: not a freiburg1/2/3 sequence; using the ROS default intrinsics (525, 525, 319.5, 239.5)", root.display());
        (525.0, 525.0, 319.5, 239.5)
    };
    Intrinsics { fx, fy, cx, cy }
}

/// A ground-truth line's camera-to-world matrix (row-major).
pub fn pose_matrix(values: &[f64; 7]) -> [f64; 16] {
    let [tx, ty, tz, qx, qy, qz, qw] = *values;
    let rotation =
        UnitQuaternion::from_quaternion(Quaternion::new(qw, qx, qy, qz)).to_rotation_matrix();
    let r = rotation.matrix();
    [
        r[(0, 0)],
        r[(0, 1)],
        r[(0, 2)],
        tx, //
        r[(1, 0)],
        r[(1, 1)],
        r[(1, 2)],
        ty, //
        r[(2, 0)],
        r[(2, 1)],
        r[(2, 2)],
        tz, //
        0.0,
        0.0,
        0.0,
        1.0,
    ]
}

pub fn layout(root: &Path) -> Result<Layout, OperatorError> {
    let rgb = read_list(&root.join("rgb.txt"))?;
    let depth = read_list(&root.join("depth.txt"))?;
    let truth_path = root.join("groundtruth.txt");
    let truth = read_list(&truth_path)?;
    let stamps = |list: &[(f64, Vec<String>)]| list.iter().map(|(t, _)| *t).collect::<Vec<_>>();
    let pairs = associate(&stamps(&rgb), &stamps(&depth), MAX_DIFFERENCE_S);
    let pair_stamps: Vec<f64> = pairs.iter().map(|&(i, _)| rgb[i].0).collect();
    let with_truth = associate(&pair_stamps, &stamps(&truth), MAX_DIFFERENCE_S);
    if pairs.len() > with_truth.len() {
        tracing::warn!(
            "{}: {} of {} colour/depth pairs have no ground-truth pose within {MAX_DIFFERENCE_S} s and are left out",
            root.display(),
            pairs.len() - with_truth.len(),
            pairs.len()
        );
    }
    let mut frames = Vec::with_capacity(with_truth.len());
    for (position, (pair, truth_index)) in with_truth.into_iter().enumerate() {
        let (rgb_index, depth_index) = pairs[pair];
        let file = |entry: &(f64, Vec<String>), list: &str| {
            entry.1.first().map(|name| root.join(name)).ok_or_else(|| {
                OperatorError::file(
                    root.join(list),
                    format!("timestamp {} has no file name", entry.0),
                )
            })
        };
        let values = &truth[truth_index].1;
        let numbers: Vec<f64> = values.iter().filter_map(|v| v.parse().ok()).collect();
        let pose = match <[f64; 7]>::try_from(numbers.as_slice()) {
            Ok(values) => PoseSource::Inline(pose_matrix(&values), truth_path.clone()),
            Err(_) => PoseSource::Missing(
                truth_path.clone(),
                format!(
                    "timestamp {}: expected tx ty tz qx qy qz qw",
                    truth[truth_index].0
                ),
            ),
        };
        frames.push(FrameFiles {
            index: position as u64,
            timestamp_s: Some(rgb[rgb_index].0),
            color: file(&rgb[rgb_index], "rgb.txt")?,
            depth: file(&depth[depth_index], "depth.txt")?,
            pose,
        });
    }
    Ok(Layout {
        frames,
        intrinsics: intrinsics_for(root),
        declared_size: None,
        default_depth_scale: 5000.0,
        resize_color_to_depth: false,
        skip_invalid_poses: false,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn association_is_greedy_closest_first_each_stamp_once() {
        // Candidates under 0.02: (0,0) 0.015, (0,1) 0.005, (1,1) 0.004, (2,2) 0.010.
        // Closest first: (1,1) takes second[1], so first[0] cannot have its nearest (0,1)
        // and gets (0,0) after (2,2).
        let first = [1.000, 1.009, 2.000];
        let second = [0.985, 1.005, 2.010];
        assert_eq!(
            associate(&first, &second, 0.02),
            vec![(0, 0), (1, 1), (2, 2)]
        );
        // Beyond the limit: nothing.
        assert!(associate(&[0.0], &[0.03], 0.02).is_empty());
    }

    #[test]
    fn quaternion_pose_by_hand() {
        // 90° about z: qz = qw = sqrt(1/2); x axis maps to y.
        let h = std::f64::consts::FRAC_1_SQRT_2;
        let m = pose_matrix(&[1.0, 2.0, 3.0, 0.0, 0.0, h, h]);
        let expected = [
            0.0, -1.0, 0.0, 1.0, 1.0, 0.0, 0.0, 2.0, 0.0, 0.0, 1.0, 3.0, 0.0, 0.0, 0.0, 1.0,
        ];
        for (a, b) in m.iter().zip(expected) {
            assert!((a - b).abs() < 1e-12, "{m:?}");
        }
    }

    #[test]
    fn layout_lists_associated_frames_with_their_poses() {
        let dir = tempfile::tempdir().unwrap();
        let root = dir.path().join("rgbd_dataset_freiburg1_xyz");
        std::fs::create_dir_all(&root).unwrap();
        std::fs::write(
            root.join("rgb.txt"),
            "# color images\n10.000 rgb/a.png\n10.033 rgb/b.png\n10.500 rgb/c.png\n",
        )
        .unwrap();
        std::fs::write(
            root.join("depth.txt"),
            "# depth\n10.010 depth/a.png\n10.030 depth/b.png\n10.505 depth/c.png\n",
        )
        .unwrap();
        // No pose near 10.5: that pair is left out.
        std::fs::write(
            root.join("groundtruth.txt"),
            "# timestamp tx ty tz qx qy qz qw\n9.995 1 2 3 0 0 0 1\n10.040 4 5 6 0 0 0 1\n",
        )
        .unwrap();
        let layout = layout(&root).unwrap();
        assert_eq!(layout.frames.len(), 2);
        assert_eq!(layout.frames[0].color, root.join("rgb/a.png"));
        assert_eq!(layout.frames[0].depth, root.join("depth/a.png"));
        assert_eq!(layout.frames[1].depth, root.join("depth/b.png"));
        // The colour image's stamp is the frame's time.
        let stamps: Vec<_> = layout.frames.iter().map(|f| f.timestamp_s).collect();
        assert_eq!(stamps, [Some(10.000), Some(10.033)]);
        let PoseSource::Inline(pose, _) = &layout.frames[1].pose else {
            panic!("pose not inline");
        };
        assert_eq!([pose[3], pose[7], pose[11]], [4.0, 5.0, 6.0]);
        assert_eq!(layout.intrinsics.fx, 517.3);
        assert_eq!(layout.default_depth_scale, 5000.0);
    }
}
