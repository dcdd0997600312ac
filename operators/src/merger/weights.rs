//! The per-view merge weight w = w_d * w_s * w_p (paper, appendix "Mask Merging").

/// The depth weight's shape: 1 inside [near, far] metres, decaying as exp(-alpha * distance)
/// outside.
#[derive(Clone, Copy, Debug)]
pub struct DepthWeight {
    pub alpha: f32,
    pub near_m: f32,
    pub far_m: f32,
}

impl DepthWeight {
    /// The paper's values: alpha = 0.5, full weight between 1.5 m and 2.5 m.
    pub const PAPER: DepthWeight = DepthWeight {
        alpha: 0.5,
        near_m: 1.5,
        far_m: 2.5,
    };

    /// w_d for a mask whose mean depth is `mean_depth_m`.
    pub fn at(&self, mean_depth_m: f32) -> f32 {
        if mean_depth_m <= self.near_m {
            (-self.alpha * (self.near_m - mean_depth_m)).exp()
        } else if mean_depth_m <= self.far_m {
            1.0
        } else {
            (-self.alpha * (mean_depth_m - self.far_m)).exp()
        }
    }
}

/// w = w_d * w_s * w_p, with w_p the mask's pixel count.
pub fn view_weight(depth: &DepthWeight, mean_depth_m: f32, semantic: f32, pixels: u32) -> f32 {
    depth.at(mean_depth_m) * semantic * pixels as f32
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn depth_weight_at_one_two_and_three_metres() {
        let w = DepthWeight::PAPER;
        // 1.0 m: exp(-0.5 * (1.5 - 1.0)) = exp(-0.25) = 0.7788.
        assert!((w.at(1.0) - 0.778_800_8).abs() < 1e-6);
        // 2.0 m: inside [1.5, 2.5].
        assert_eq!(w.at(2.0), 1.0);
        // 3.0 m: exp(-0.5 * (3.0 - 2.5)) = exp(-0.25).
        assert!((w.at(3.0) - 0.778_800_8).abs() < 1e-6);
        // Continuous at the knees.
        assert_eq!(w.at(1.5), 1.0);
        assert_eq!(w.at(2.5), 1.0);
    }

    #[test]
    fn view_weight_multiplies_the_terms() {
        let w = view_weight(&DepthWeight::PAPER, 3.0, 0.5, 200);
        assert!((w - 0.778_800_8 * 0.5 * 200.0).abs() < 1e-3);
    }
}
