//! Ground-truth point clouds with a class and an instance per point, from three sources:
//! core3d's synthetic scenes (`gt/points.ply` + `gt/classes.json`), Replica
//! (`mesh_semantic.ply` + `info_semantic.json`) and ScanNet (`*_vh_clean_2.labels.ply`, with
//! class names from `--classes`).

use crate::map_writer::ply::{read_ply_with, PlyData};
use serde::Deserialize;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// Points with a class and an instance each, and the class names.
#[derive(Clone, Debug, Default)]
pub struct GroundTruth {
    pub points: Vec<[f32; 3]>,
    pub class_of_point: Vec<u32>,
    pub instance_of_point: Vec<u32>,
    /// Class id -> name.
    pub classes: BTreeMap<u32, String>,
}

impl GroundTruth {
    pub fn class_name(&self, id: u32) -> Option<&str> {
        self.classes.get(&id).map(String::as_str)
    }

    /// The names of the classes at least one point carries, in class-id order, each once: a
    /// scene's own class list for zero-shot labels. Points of no class (Replica's
    /// "undefined", ScanNet's "unlabeled") name nothing to prompt, so they are left out.
    pub fn present_class_names(&self) -> Vec<String> {
        let present: std::collections::BTreeSet<u32> =
            self.class_of_point.iter().copied().collect();
        let mut names: Vec<String> = Vec::new();
        for name in present.iter().filter_map(|id| self.class_name(*id)) {
            let unlabelled = ["undefined", "unlabeled", "unlabelled"]
                .iter()
                .any(|none| name.eq_ignore_ascii_case(none));
            if !unlabelled && !names.iter().any(|known| known == name) {
                names.push(name.to_string());
            }
        }
        names
    }

    /// Whether every class is named by its id only (a ScanNet scene read without a class
    /// table): nothing a text prompt could use.
    pub fn names_are_ids(&self) -> bool {
        !self.classes.is_empty() && self.classes.iter().all(|(id, name)| *name == id_name(*id))
    }

    pub fn class_id(&self, name: &str) -> Option<u32> {
        let wanted = name.trim().to_lowercase();
        self.classes
            .iter()
            .find(|(_, n)| n.to_lowercase() == wanted)
            .map(|(id, _)| *id)
    }
}

/// The name of class `id` where no class table names it.
fn id_name(id: u32) -> String {
    format!("class{id}")
}

#[derive(Debug, thiserror::Error)]
#[error("{}: {message}", path.display())]
pub struct GroundTruthError {
    pub path: PathBuf,
    pub message: String,
}

fn fail(path: &Path, message: impl std::fmt::Display) -> GroundTruthError {
    GroundTruthError {
        path: path.to_path_buf(),
        message: message.to_string(),
    }
}

#[derive(Deserialize)]
struct ClassEntry {
    id: u32,
    name: String,
}

#[derive(Deserialize)]
struct ClassesFile {
    classes: Vec<ClassEntry>,
}

/// Reads a class table: core3d's `{"classes": [{"id", "name"}]}`, or a plain `id name` per
/// line text file (as for ScanNet label sets; `#` lines are comments).
pub fn read_classes(path: &Path) -> Result<BTreeMap<u32, String>, GroundTruthError> {
    let text = std::fs::read_to_string(path).map_err(|e| fail(path, e))?;
    if text.trim_start().starts_with('{') {
        let file: ClassesFile =
            serde_json::from_str(&text).map_err(|e| fail(path, format!("malformed JSON: {e}")))?;
        return Ok(file.classes.into_iter().map(|c| (c.id, c.name)).collect());
    }
    let mut classes = BTreeMap::new();
    for (number, line) in text
        .lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty() && !l.trim_start().starts_with('#'))
    {
        let (id, name) = line
            .trim()
            .split_once(char::is_whitespace)
            .ok_or_else(|| fail(path, format!("line {}: expected `id name`", number + 1)))?;
        let id: u32 = id
            .parse()
            .map_err(|_| fail(path, format!("line {}: `{id}` is not an id", number + 1)))?;
        classes.insert(id, name.trim().to_string());
    }
    Ok(classes)
}

fn property(data: &PlyData, name: &str, path: &Path) -> Result<Vec<u32>, GroundTruthError> {
    data.vertex_properties
        .get(name)
        .map(|values| values.iter().map(|&v| v as u32).collect())
        .ok_or_else(|| fail(path, format!("no vertex property `{name}`")))
}

/// Reads ground truth from `dir`: a core3d synthetic scene (`gt/`), a Replica scene
/// (`habitat/mesh_semantic.ply` or `mesh_semantic.ply` with `info_semantic.json`), or a
/// ScanNet scene (`*_vh_clean_2.labels.ply`; class names from `classes`, else the ids).
pub fn read_ground_truth(
    dir: &Path,
    classes: Option<&Path>,
) -> Result<GroundTruth, GroundTruthError> {
    let synthetic = dir.join("gt/points.ply");
    if synthetic.exists() {
        let data = read_ply_with(&synthetic, &["class_id", "instance_id"])
            .map_err(|e| fail(&synthetic, e.message))?;
        let class_table = classes.map_or_else(|| dir.join("gt/classes.json"), Path::to_path_buf);
        return Ok(GroundTruth {
            class_of_point: property(&data, "class_id", &synthetic)?,
            instance_of_point: property(&data, "instance_id", &synthetic)?,
            points: data.vertices,
            classes: read_classes(&class_table)?,
        });
    }
    for replica in [
        dir.join("habitat/mesh_semantic.ply"),
        dir.join("mesh_semantic.ply"),
    ] {
        if replica.exists() {
            return read_replica(&replica, classes);
        }
    }
    let scannet = std::fs::read_dir(dir)
        .map_err(|e| fail(dir, e))?
        .filter_map(|e| e.ok())
        .map(|e| e.path())
        .find(|p| p.to_string_lossy().ends_with("_vh_clean_2.labels.ply"));
    if let Some(scannet) = scannet {
        let data = read_ply_with(&scannet, &["label"]).map_err(|e| fail(&scannet, e.message))?;
        let labels = property(&data, "label", &scannet)?;
        let class_table = match classes {
            Some(path) => read_classes(path)?,
            None => labels.iter().map(|&id| (id, id_name(id))).collect(),
        };
        // ScanNet's labels.ply has no instances; each class counts as one instance.
        return Ok(GroundTruth {
            instance_of_point: labels.clone(),
            class_of_point: labels,
            points: data.vertices,
            classes: class_table,
        });
    }
    Err(fail(
        dir,
        "no ground truth found (expected gt/points.ply, mesh_semantic.ply or *_vh_clean_2.labels.ply)",
    ))
}

#[derive(Deserialize)]
struct ReplicaObject {
    id: u32,
    class_id: u32,
}

#[derive(Deserialize)]
struct ReplicaClass {
    id: u32,
    name: String,
}

#[derive(Deserialize)]
struct ReplicaInfo {
    objects: Vec<ReplicaObject>,
    classes: Vec<ReplicaClass>,
}

/// Replica: faces carry `object_id`; `info_semantic.json` maps objects to classes. Each vertex
/// takes the object of the first face that uses it.
fn read_replica(mesh: &Path, classes: Option<&Path>) -> Result<GroundTruth, GroundTruthError> {
    let info_path = mesh.with_file_name("info_semantic.json");
    let text = std::fs::read_to_string(&info_path).map_err(|e| fail(&info_path, e))?;
    let info: ReplicaInfo = serde_json::from_str(&text)
        .map_err(|e| fail(&info_path, format!("malformed JSON: {e}")))?;
    let data = read_ply_with(mesh, &[]).map_err(|e| fail(mesh, e.message))?;
    let object_of_face = data
        .face_properties
        .get("object_id")
        .ok_or_else(|| fail(mesh, "faces have no `object_id`"))?;
    let class_of_object: BTreeMap<u32, u32> =
        info.objects.iter().map(|o| (o.id, o.class_id)).collect();
    let mut instance = vec![u32::MAX; data.vertices.len()];
    for (face, corners) in data.faces.iter().enumerate() {
        let object = object_of_face.get(face).copied().unwrap_or(0.0) as u32;
        for &vertex in corners {
            if let Some(slot) = instance.get_mut(vertex as usize) {
                if *slot == u32::MAX {
                    *slot = object;
                }
            }
        }
    }
    let keep: Vec<usize> = (0..data.vertices.len())
        .filter(|&v| instance[v] != u32::MAX)
        .collect();
    let class_table = match classes {
        Some(path) => read_classes(path)?,
        None => info.classes.into_iter().map(|c| (c.id, c.name)).collect(),
    };
    Ok(GroundTruth {
        points: keep.iter().map(|&v| data.vertices[v]).collect(),
        class_of_point: keep
            .iter()
            .map(|&v| class_of_object.get(&instance[v]).copied().unwrap_or(0))
            .collect(),
        instance_of_point: keep.iter().map(|&v| instance[v]).collect(),
        classes: class_table,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_present_classes_are_those_points_carry_once_each_in_id_order() {
        let truth = GroundTruth {
            points: vec![[0.0; 3]; 5],
            class_of_point: vec![7, 2, 7, 9, 0],
            instance_of_point: vec![0, 1, 0, 2, 3],
            classes: [
                (0, "Undefined"),
                (2, "chair"),
                (5, "lamp"),
                (7, "table"),
                (9, "chair"),
            ]
            .into_iter()
            .map(|(id, name)| (id, name.to_string()))
            .collect(),
        };
        // lamp (5) has no point; chair is named by two ids; "undefined" is no class.
        assert_eq!(truth.present_class_names(), vec!["chair", "table"]);
    }

    #[test]
    fn replica_faces_label_their_vertices() {
        let dir = tempfile::tempdir().unwrap();
        std::fs::write(
            dir.path().join("mesh_semantic.ply"),
            "ply\nformat ascii 1.0\nelement vertex 5\nproperty float x\nproperty float y\nproperty float z\nelement face 2\nproperty list uchar int vertex_indices\nproperty int object_id\nend_header\n0 0 0\n1 0 0\n0 1 0\n5 5 5\n9 9 9\n3 0 1 2 7\n3 1 2 3 8\n",
        )
        .unwrap();
        std::fs::write(
            dir.path().join("info_semantic.json"),
            r#"{"objects": [{"id": 7, "class_id": 3}, {"id": 8, "class_id": 4}], "classes": [{"id": 3, "name": "chair"}, {"id": 4, "name": "table"}]}"#,
        )
        .unwrap();
        let gt = read_ground_truth(dir.path(), None).unwrap();
        // Vertex 4 is in no face and is dropped; vertex 3 belongs to object 8 (table).
        assert_eq!(gt.points.len(), 4);
        assert_eq!(gt.instance_of_point, vec![7, 7, 7, 8]);
        assert_eq!(gt.class_of_point, vec![3, 3, 3, 4]);
        assert_eq!(gt.class_name(4), Some("table"));
        assert_eq!(gt.class_id("Chair"), Some(3));
    }

    #[test]
    fn scannet_labels_with_a_class_table() {
        let dir = tempfile::tempdir().unwrap();
        std::fs::write(
            dir.path().join("scene0000_00_vh_clean_2.labels.ply"),
            "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\nproperty ushort label\nend_header\n0 0 0 5\n1 0 0 5\n0 1 0 2\n",
        )
        .unwrap();
        let table = dir.path().join("classes.txt");
        std::fs::write(&table, "# NYU40 ids\n2 floor\n5 chair\n").unwrap();
        let gt = read_ground_truth(dir.path(), Some(&table)).unwrap();
        assert_eq!(gt.class_of_point, vec![5, 5, 2]);
        assert_eq!(gt.class_name(2), Some("floor"));
        assert!(!gt.names_are_ids());
        // Without the table the ids are the only names.
        let ids_only = read_ground_truth(dir.path(), None).unwrap();
        assert_eq!(ids_only.class_name(5), Some("class5"));
        assert!(ids_only.names_are_ids());
        assert!(read_ground_truth(&dir.path().join("missing"), None).is_err());
    }
}
