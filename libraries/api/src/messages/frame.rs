use crate::buffers::F32Array;
use crate::message::Message;
use nalgebra::{Matrix4, Point3, Vector3};
use serde::{Deserialize, Serialize};

/// Pinhole intrinsics in pixels; pixel (u, v) has its centre at integer coordinates.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Intrinsics {
    pub fx: f64,
    pub fy: f64,
    pub cx: f64,
    pub cy: f64,
}

impl Intrinsics {
    /// The camera-frame point (OpenCV axes: x right, y down, z forward) seen at pixel (u, v)
    /// at depth `depth_m`.
    pub fn back_project(&self, u: f64, v: f64, depth_m: f64) -> Vector3<f64> {
        Vector3::new(
            (u - self.cx) * depth_m / self.fx,
            (v - self.cy) * depth_m / self.fy,
            depth_m,
        )
    }

    /// The pixel where a camera-frame point projects, or `None` behind the camera.
    pub fn project(&self, point_camera: &Vector3<f64>) -> Option<(f64, f64)> {
        if point_camera.z <= 0.0 {
            return None;
        }
        Some((
            self.fx * point_camera.x / point_camera.z + self.cx,
            self.fy * point_camera.y / point_camera.z + self.cy,
        ))
    }
}

/// One RGB-D frame with its camera. Version 1.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Frame {
    /// Index of the frame in its recording (not the position in the stream).
    pub index: u64,
    pub timestamp_s: f64,
    pub width: u32,
    pub height: u32,
    /// Row-major RGB, 3 bytes a pixel.
    #[serde(with = "serde_bytes")]
    pub rgb: Vec<u8>,
    /// Row-major depth in metres; 0 where invalid.
    pub depth_m: F32Array,
    /// Row-major 4x4 camera-to-world transform (OpenCV camera axes).
    pub camera_to_world: [f64; 16],
    pub intrinsics: Intrinsics,
    /// Where the frame came from (its colour image path), for reports and view selection.
    pub source: String,
}

impl Message for Frame {
    const NAME: &'static str = "core3d.Frame";
    const VERSION: u16 = 1;

    fn check(&self) -> Result<(), String> {
        self.check_sizes()
    }
}

/// Whether a depth sample (metres) is a measurement: positive and finite. 0 and NaN are what
/// sensors and datasets write where they have none.
pub fn valid_depth(depth_m: f32) -> bool {
    depth_m > 0.0 && depth_m.is_finite()
}

impl Frame {
    pub fn pixel_count(&self) -> usize {
        self.width as usize * self.height as usize
    }

    pub fn depth_at(&self, x: u32, y: u32) -> f32 {
        self.depth_m.0[(y * self.width + x) as usize]
    }

    pub fn rgb_at(&self, x: u32, y: u32) -> [u8; 3] {
        let offset = 3 * (y * self.width + x) as usize;
        [self.rgb[offset], self.rgb[offset + 1], self.rgb[offset + 2]]
    }

    pub fn camera_to_world_matrix(&self) -> Matrix4<f64> {
        Matrix4::from_row_slice(&self.camera_to_world)
    }

    /// The world point seen at pixel (x, y), or `None` where depth is invalid.
    pub fn world_point(&self, x: u32, y: u32) -> Option<Point3<f64>> {
        let depth = self.depth_at(x, y);
        if depth <= 0.0 || !depth.is_finite() {
            return None;
        }
        let camera = self
            .intrinsics
            .back_project(x as f64, y as f64, depth as f64);
        Some(
            self.camera_to_world_matrix()
                .transform_point(&Point3::from(camera)),
        )
    }

    /// Checks that buffer sizes agree with the declared resolution.
    pub fn check_sizes(&self) -> Result<(), String> {
        let pixels = self.pixel_count();
        if self.rgb.len() != pixels * 3 {
            return Err(format!(
                "rgb has {} bytes, expected {} for {}x{}",
                self.rgb.len(),
                pixels * 3,
                self.width,
                self.height
            ));
        }
        if self.depth_m.len() != pixels {
            return Err(format!(
                "depth has {} values, expected {} for {}x{}",
                self.depth_m.len(),
                pixels,
                self.width,
                self.height
            ));
        }
        Ok(())
    }

    pub fn camera_view(&self) -> CameraView {
        CameraView {
            frame_index: self.index,
            width: self.width,
            height: self.height,
            intrinsics: self.intrinsics,
            camera_to_world: self.camera_to_world,
            source: self.source.clone(),
        }
    }
}

/// Row-major camera-to-world pose of a camera at `position` looking at `target`, world z up,
/// OpenCV camera axes (x right, y down, z forward). `target` must not lie straight above or
/// below `position`.
pub fn look_at(position: [f64; 3], target: [f64; 3]) -> [f64; 16] {
    let position = Vector3::from(position);
    let forward = (Vector3::from(target) - position).normalize();
    let right = forward.cross(&Vector3::z()).normalize();
    let down = forward.cross(&right);
    [
        right.x, down.x, forward.x, position.x, //
        right.y, down.y, forward.y, position.y, //
        right.z, down.z, forward.z, position.z, //
        0.0, 0.0, 0.0, 1.0,
    ]
}

/// Where a camera was for one frame: enough to project map points into that frame later.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CameraView {
    pub frame_index: u64,
    pub width: u32,
    pub height: u32,
    pub intrinsics: Intrinsics,
    pub camera_to_world: [f64; 16],
    pub source: String,
}
