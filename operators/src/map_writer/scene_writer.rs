//! The scene writer: every frame's valid-depth pixels lifted to the world with their RGB,
//! averaged per voxel, written at end of stream as `scene.ply` — the reconstruction that
//! `core3d eval semseg` resamples the object map onto (ConceptGraphs' protocol), so that
//! regions no object covers count.

use super::{ply, write_atomically};
use core3d_api::InPort;
use core3d_api::{
    require_non_negative, valid_depth, BuildContext, Frame, Input, NodeInstance, Operator,
    OperatorDescriptor, OperatorError, Outputs, ParamDocs, ParamLink, ParamProblem, Params,
};
use core3d_geometry::{fast_hash::IntMap, voxel};
use serde::{Deserialize, Serialize};
use std::path::PathBuf;

pub const SCENE_PLY: &str = "scene.ply";

#[derive(Clone, Debug, Serialize, Deserialize, ParamDocs)]
#[serde(default, deny_unknown_fields)]
pub struct SceneWriterParams {
    /// folder under the run's --out folder to write into (empty: --out itself)
    pub subdir: String,
    /// voxel edge (m) the scene's points are averaged over; in a graph with a back_projector it
    /// follows that node's voxel_size (a different value is rejected); 0 keeps every pixel
    pub voxel_size: f32,
}

impl Default for SceneWriterParams {
    fn default() -> Self {
        Self {
            subdir: String::new(),
            // The back-projector's default, so the scene has the objects' point density.
            voxel_size: 0.01,
        }
    }
}

impl Params for SceneWriterParams {
    fn check(&self) -> Vec<ParamProblem> {
        let mut problems = Vec::new();
        require_non_negative(&mut problems, "voxel_size", self.voxel_size as f64);
        problems
    }
}

const FRAMES: InPort<Frame> = InPort::new("frames");

pub fn descriptor() -> OperatorDescriptor {
    OperatorDescriptor::new::<SceneWriterParams, _>(
        "map_writer/scene",
        "Writes scene.ply: all frames' valid-depth points with RGB, voxel-averaged (for eval semseg)",
        |params, context: &BuildContext| {
            Ok(NodeInstance::Operator(Box::new(SceneWriter {
                dir: context.out_dir.join(&params.subdir),
                cloud: VoxelCloud::new(params.voxel_size),
            })))
        },
    )
    .input(FRAMES.spec("the recording's frames"))
    .follows(ParamLink {
        param: "voxel_size",
        leader_kind: crate::back_projector::KIND,
        leader_param: "voxel_size",
        why: "scene.ply is voxel-downsampled at the back-projector's voxel size, so that `eval semseg` resamples onto the objects' point density",
    })
    .formerly("scene_writer")
}

/// Points and colours summed per voxel as frames arrive, so memory follows the scene's size,
/// not the recording's length.
pub struct VoxelCloud {
    voxel_size: f32,
    slot_of: IntMap<u64, usize>,
    /// x, y, z, r, g, b sums and the count, per voxel in order of first appearance.
    sums: Vec<([f64; 6], u32)>,
}

impl VoxelCloud {
    pub fn new(voxel_size: f32) -> Self {
        Self {
            voxel_size,
            slot_of: IntMap::default(),
            sums: Vec::new(),
        }
    }

    pub fn add(&mut self, point: [f32; 3], color: [u8; 3]) {
        let slot = if self.voxel_size > 0.0 {
            let key = voxel::pack(voxel::voxel_of(point, self.voxel_size));
            let next = self.sums.len();
            *self.slot_of.entry(key).or_insert(next)
        } else {
            self.sums.len()
        };
        if slot == self.sums.len() {
            self.sums.push(([0.0; 6], 0));
        }
        let (sum, count) = &mut self.sums[slot];
        for axis in 0..3 {
            sum[axis] += point[axis] as f64;
            sum[3 + axis] += color[axis] as f64;
        }
        *count += 1;
    }

    /// Every valid-depth pixel of `frame`, lifted with the pinhole model and the camera pose.
    pub fn add_frame(&mut self, frame: &Frame) {
        let pose = frame.camera_to_world_matrix();
        let rotation = pose.fixed_view::<3, 3>(0, 0).into_owned();
        let translation = pose.fixed_view::<3, 1>(0, 3).into_owned();
        for y in 0..frame.height {
            for x in 0..frame.width {
                let depth = frame.depth_at(x, y);
                if !valid_depth(depth) {
                    continue;
                }
                let camera = frame
                    .intrinsics
                    .back_project(x as f64, y as f64, depth as f64);
                let world = rotation * camera + translation;
                self.add(
                    [world.x as f32, world.y as f32, world.z as f32],
                    frame.rgb_at(x, y),
                );
            }
        }
    }

    /// Interleaved xyz and RGB of the voxel averages.
    pub fn points(&self) -> (Vec<f32>, Vec<u8>) {
        let mut points = Vec::with_capacity(3 * self.sums.len());
        let mut colors = Vec::with_capacity(3 * self.sums.len());
        for (sum, count) in &self.sums {
            let n = *count as f64;
            points.extend(sum[..3].iter().map(|s| (s / n) as f32));
            colors.extend(sum[3..].iter().map(|s| (s / n).round() as u8));
        }
        (points, colors)
    }
}

struct SceneWriter {
    dir: PathBuf,
    cloud: VoxelCloud,
}

impl Operator for SceneWriter {
    fn process(&mut self, input: &Input, _outputs: &mut Outputs<'_>) -> Result<(), OperatorError> {
        let frame = FRAMES.get(input)?;
        self.cloud.add_frame(&frame);
        Ok(())
    }

    fn finish(&mut self, _outputs: &mut Outputs<'_>) -> Result<(), OperatorError> {
        std::fs::create_dir_all(&self.dir).map_err(|e| OperatorError::write(&self.dir, e))?;
        let (points, colors) = self.cloud.points();
        write_atomically(&self.dir.join(SCENE_PLY), |w| {
            ply::write_points(w, &points, &colors)
        })?;
        tracing::info!(dir = %self.dir.display(), points = points.len() / 3, "scene written");
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn points_in_one_voxel_are_averaged_and_others_kept_apart() {
        let mut cloud = VoxelCloud::new(0.1);
        cloud.add([0.01, 0.01, 0.01], [10, 20, 30]);
        cloud.add([0.03, 0.05, 0.07], [20, 40, 61]);
        cloud.add([0.25, 0.0, 0.0], [1, 2, 3]);
        let (points, colors) = cloud.points();
        let expected = [0.02, 0.03, 0.04, 0.25, 0.0, 0.0];
        assert_eq!(points.len(), 6);
        for (p, e) in points.iter().zip(expected) {
            assert!((p - e).abs() < 1e-6, "{points:?}");
        }
        // (30 + 61) / 2 = 45.5 rounds to 46.
        assert_eq!(colors, vec![15, 30, 46, 1, 2, 3]);
    }

    #[test]
    fn voxel_size_zero_keeps_every_point() {
        let mut cloud = VoxelCloud::new(0.0);
        cloud.add([0.0; 3], [0; 3]);
        cloud.add([0.0; 3], [0; 3]);
        assert_eq!(cloud.points().0.len(), 6);
    }
}
