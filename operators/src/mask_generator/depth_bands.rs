//! The simplest learning-free mask generator: one mask per depth band. Pixels whose depth lies
//! in `[near_m + k * band_m, near_m + (k + 1) * band_m)` form mask `k`; the back-projector's
//! DBSCAN split then separates the objects inside a band. Its arithmetic is plain f32 so that
//! other implementations (the numpy one in `python/examples/depth_bands.py`) agree bit for bit.

use core3d_api::{
    require_non_negative, require_positive, valid_depth, BuildContext, Frame, Mask, NodeInstance,
    OperatorError, ParamDocs, ParamProblem, Params,
};
use serde::{Deserialize, Serialize};

#[derive(Clone, Debug, Serialize, Deserialize, ParamDocs)]
#[serde(default, deny_unknown_fields)]
pub struct DepthBandsParams {
    /// depth range of one band (m)
    pub band_m: f32,
    /// bands start at this depth (m); nearer pixels are not masked
    pub near_m: f32,
    /// pixels at or beyond this depth (m) are not masked
    pub far_m: f32,
    /// bands covering fewer pixels give no mask
    pub min_area: u32,
}

impl Default for DepthBandsParams {
    fn default() -> Self {
        Self {
            band_m: 0.5,
            near_m: 0.0,
            far_m: 10.0,
            min_area: 400,
        }
    }
}

impl Params for DepthBandsParams {
    fn check(&self) -> Vec<ParamProblem> {
        let mut problems = Vec::new();
        require_positive(&mut problems, "band_m", self.band_m as f64);
        require_non_negative(&mut problems, "near_m", self.near_m as f64);
        // NaN fails too.
        if self.far_m.partial_cmp(&self.near_m) != Some(std::cmp::Ordering::Greater) {
            problems.push(ParamProblem::new("far_m", "far_m must be above near_m"));
        }
        problems
    }
}

pub fn build(
    params: DepthBandsParams,
    context: &BuildContext,
) -> Result<NodeInstance, OperatorError> {
    super::frame_masks_node(DepthBands { params }, context)
}

struct DepthBands {
    params: DepthBandsParams,
}

impl DepthBands {
    /// The band of a depth value, or `None` for invalid depth and depth outside [near, far).
    fn band(&self, depth: f32) -> Option<u32> {
        let p = &self.params;
        if !valid_depth(depth) || depth < p.near_m || depth >= p.far_m {
            return None;
        }
        Some(((depth - p.near_m) / p.band_m).floor() as u32)
    }

    /// One mask per band with at least `min_area` pixels, nearest band first.
    fn masks(&self, frame: &Frame) -> Vec<Mask> {
        let mut pixels: std::collections::BTreeMap<u32, Vec<(u32, u32)>> = Default::default();
        for y in 0..frame.height {
            for x in 0..frame.width {
                if let Some(band) = self.band(frame.depth_at(x, y)) {
                    pixels.entry(band).or_default().push((x, y));
                }
            }
        }
        super::region_masks(pixels.values(), self.params.min_area)
    }
}

impl super::FrameMasks for DepthBands {
    fn masks(&self, frame: &Frame) -> Vec<Mask> {
        DepthBands::masks(self, frame)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use core3d_api::{F32Array, Intrinsics};

    fn frame(depth: Vec<f32>, width: u32) -> Frame {
        let height = depth.len() as u32 / width;
        Frame {
            index: 0,
            timestamp_s: 0.0,
            width,
            height,
            rgb: vec![0; depth.len() * 3],
            depth_m: F32Array(depth),
            camera_to_world: [0.0; 16],
            intrinsics: Intrinsics {
                fx: 1.0,
                fy: 1.0,
                cx: 0.0,
                cy: 0.0,
            },
            source: "test".into(),
        }
    }

    fn generator(band_m: f32, near_m: f32, far_m: f32, min_area: u32) -> DepthBands {
        DepthBands {
            params: DepthBandsParams {
                band_m,
                near_m,
                far_m,
                min_area,
            },
        }
    }

    #[test]
    fn bands_by_hand() {
        // 4x2: row 0 = 0.2 0.7 0.4 0 (invalid), row 1 = 1.2 0.9 NaN 0.5.
        // band 0.5 from 0: 0.2, 0.4 -> band 0; 0.7, 0.9, 0.5 -> band 1; 1.2 -> band 2.
        let depth = vec![0.2, 0.7, 0.4, 0.0, 1.2, 0.9, f32::NAN, 0.5];
        let masks = generator(0.5, 0.0, 10.0, 1).masks(&frame(depth, 4));
        assert_eq!(masks.len(), 3);
        assert_eq!(masks[0].area, 2);
        assert!(masks[0].contains(0, 0) && masks[0].contains(2, 0));
        assert_eq!(
            (
                masks[0].bbox.x0,
                masks[0].bbox.y0,
                masks[0].bbox.x1,
                masks[0].bbox.y1
            ),
            (0, 0, 3, 1)
        );
        assert_eq!(masks[1].area, 3);
        assert!(masks[1].contains(1, 0) && masks[1].contains(1, 1) && masks[1].contains(3, 1));
        assert_eq!(masks[2].area, 1);
        assert!(masks[2].contains(0, 1));
    }

    #[test]
    fn near_far_and_min_area_cut() {
        let depth = vec![0.2, 0.7, 0.4, 0.0, 1.2, 0.9, f32::NAN, 0.5];
        // From 0.5 to 1.0: 0.7, 0.9, 0.5 in band 0; 1.2 is beyond far.
        let masks = generator(0.5, 0.5, 1.0, 1).masks(&frame(depth.clone(), 4));
        assert_eq!(masks.len(), 1);
        assert_eq!(masks[0].area, 3);
        // min_area 3 drops the bands of 2 and 1 pixels.
        let masks = generator(0.5, 0.0, 10.0, 3).masks(&frame(depth, 4));
        assert_eq!(masks.len(), 1);
        assert_eq!(masks[0].area, 3);
    }

    #[test]
    fn bad_params_are_problems() {
        let problems = DepthBandsParams {
            band_m: 0.0,
            near_m: 2.0,
            far_m: 1.0,
            min_area: 0,
        }
        .check();
        assert_eq!(problems.len(), 2, "{problems:?}");
    }
}
