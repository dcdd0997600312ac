//! The map writer: writes the object map as `map.ply` (one colour per object), `objects.json`
//! (a summary per object) and `map.c3d` (the whole map in the core3d codec, for queries).
//! Each file is written to a temporary name and renamed, so a reader never sees half a file.

pub mod label_record;
pub mod ply;
pub mod scene_writer;

use core3d_api::palette::object_color;
use core3d_api::InPort;
use core3d_api::{
    codec, BuildContext, Input, MapObject, NodeInstance, ObjectMap, Operator, OperatorDescriptor,
    OperatorError, Outputs, ParamDocs, Params,
};
use serde::{Deserialize, Serialize};
use std::io::Write;
use std::path::{Path, PathBuf};

pub const MAP_PLY: &str = "map.ply";
pub const OBJECTS_JSON: &str = "objects.json";
pub const MAP_FILE: &str = "map.c3d";

#[derive(Clone, Debug, Default, Serialize, Deserialize, ParamDocs)]
#[serde(default, deny_unknown_fields)]
pub struct MapWriterParams {
    /// folder under the run's --out folder to write into (empty: --out itself)
    pub subdir: String,
}

impl Params for MapWriterParams {}

const MAP: InPort<ObjectMap> = InPort::new("map");

pub fn descriptors() -> Vec<OperatorDescriptor> {
    vec![OperatorDescriptor::new::<MapWriterParams, _>(
        "map_writer/files",
        "Writes map.ply, objects.json and map.c3d into the run's output folder",
        |params, context: &BuildContext| {
            let dir = context.out_dir.join(&params.subdir);
            // A labeler of this run writes its record after every node is built; one left by
            // an earlier run into this folder would describe another map.
            for folder in [&dir, &context.out_dir] {
                label_record::remove_label_record(folder)?;
            }
            Ok(NodeInstance::Operator(Box::new(MapWriter { dir })))
        },
    )
    .input(MAP.spec("the object map"))
    .formerly("map_writer")]
}

struct MapWriter {
    dir: PathBuf,
}

#[derive(Serialize)]
struct ObjectSummary<'a> {
    id: u32,
    n_points: usize,
    n_views: usize,
    bbox_min: [f32; 3],
    bbox_max: [f32; 3],
    centroid: [f32; 3],
    #[serde(skip_serializing_if = "Option::is_none")]
    label: Option<&'a str>,
    #[serde(skip_serializing_if = "Option::is_none")]
    score: Option<f32>,
    /// `[[label, score], ...]`, best first, from a zero-shot labeler.
    #[serde(skip_serializing_if = "<[_]>::is_empty")]
    top_labels: &'a [(String, f32)],
    /// Dimension of the object's embedding (the vector itself is in map.c3d).
    #[serde(skip_serializing_if = "Option::is_none")]
    embedding_dim: Option<usize>,
}

#[derive(Serialize)]
struct ObjectsFile<'a> {
    format: &'static str,
    version: u16,
    voxel_size: f32,
    n_frames: usize,
    objects: Vec<ObjectSummary<'a>>,
}

fn summary(object: &MapObject) -> ObjectSummary<'_> {
    ObjectSummary {
        id: object.id,
        n_points: object.point_count(),
        n_views: object.view_count(),
        bbox_min: object.bbox_min,
        bbox_max: object.bbox_max,
        centroid: object.centroid,
        label: object.label.as_deref(),
        score: object.score,
        top_labels: &object.top_labels,
        embedding_dim: object.embedding.as_ref().map(|e| e.len()),
    }
}

/// Writes `bytes` to `path` through a temporary file in the same folder.
fn write_atomically(
    path: &Path,
    write: impl FnOnce(&mut dyn Write) -> std::io::Result<()>,
) -> Result<(), OperatorError> {
    let temporary = path.with_extension("partial");
    let result = (|| {
        let file = std::fs::File::create(&temporary)?;
        let mut buffered = std::io::BufWriter::new(file);
        write(&mut buffered)?;
        buffered.flush()?;
        std::fs::rename(&temporary, path)
    })();
    result.map_err(|e| OperatorError::write(path, e))
}

/// Writes all three files of `map` into `dir`.
pub fn write_map(dir: &Path, map: &ObjectMap) -> Result<(), OperatorError> {
    std::fs::create_dir_all(dir).map_err(|e| OperatorError::write(dir, e))?;
    let total: usize = map.objects.iter().map(|o| o.points.len()).sum();
    let mut points = Vec::with_capacity(total);
    let mut colors = Vec::with_capacity(total);
    let mut object_ids = Vec::with_capacity(total / 3);
    for object in &map.objects {
        points.extend_from_slice(&object.points.0);
        let color = object_color(object.id);
        for _ in 0..object.point_count() {
            colors.extend_from_slice(&color);
        }
        object_ids.extend(std::iter::repeat_n(object.id, object.point_count()));
    }
    write_atomically(&dir.join(MAP_PLY), |w| {
        ply::write_object_points(w, &points, &colors, &object_ids)
    })?;
    let objects = ObjectsFile {
        format: "core3d.objects",
        version: 1,
        voxel_size: map.voxel_size,
        n_frames: map.cameras.len(),
        objects: map.objects.iter().map(summary).collect(),
    };
    write_atomically(&dir.join(OBJECTS_JSON), |w| {
        serde_json::to_writer_pretty(&mut *w, &objects).map_err(std::io::Error::other)?;
        w.write_all(b"\n")
    })?;
    let encoded = codec::encode(map)?;
    write_atomically(&dir.join(MAP_FILE), |w| w.write_all(&encoded))
}

/// Reads a map written by [`write_map`] (`path` is the `map.c3d` file or its folder).
pub fn read_map(path: &Path) -> Result<ObjectMap, OperatorError> {
    let file = if path.is_dir() {
        path.join(MAP_FILE)
    } else {
        path.to_path_buf()
    };
    let bytes = std::fs::read(&file).map_err(|e| OperatorError::file(&file, e))?;
    codec::decode(&bytes).map_err(|e| OperatorError::file(&file, e))
}

impl Operator for MapWriter {
    fn process(&mut self, input: &Input, _outputs: &mut Outputs<'_>) -> Result<(), OperatorError> {
        let map = MAP.get(input)?;
        write_map(&self.dir, &map)?;
        tracing::info!(dir = %self.dir.display(), objects = map.objects.len(), "map written");
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use core3d_api::{F32Array, MapObject};

    fn object(id: u32, points: Vec<f32>) -> MapObject {
        let count = points.len() / 3;
        MapObject {
            id,
            points: F32Array(points),
            colors: vec![9; 3 * count],
            ..Default::default()
        }
    }

    #[test]
    fn map_ply_carries_each_points_object_id() {
        let dir = tempfile::tempdir().unwrap();
        let map = ObjectMap {
            voxel_size: 0.05,
            cameras: Vec::new(),
            objects: vec![
                object(3, vec![0.0, 0.0, 0.0, 1.0, 0.0, 0.0]),
                object(8, vec![5.0, 5.0, 5.0]),
            ],
        };
        write_map(dir.path(), &map).unwrap();
        let data = ply::read_ply_with(&dir.path().join(MAP_PLY), &["object_id"]).unwrap();
        assert_eq!(data.vertex_properties["object_id"], vec![3.0, 3.0, 8.0]);
        assert_eq!(data.vertices[2], [5.0, 5.0, 5.0]);
        assert_eq!(data.colors[2], object_color(8));
        let json: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(dir.path().join(OBJECTS_JSON)).unwrap())
                .unwrap();
        assert_eq!(json["objects"][1]["id"], 8);
    }
}
