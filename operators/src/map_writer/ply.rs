//! PLY files: the map writer's binary point clouds, and a reader for meshes and clouds
//! (binary little-endian or ASCII) used to compare maps with ground truth.
//!
//! Written here rather than with `ply-rs-bw`: the reader converts any scalar property type (the
//! crate's vertex type needs a setter per type, and by default ignores one it lacks, leaving
//! zero) and triangulates faces, and the writer writes the map's flat arrays as they are;
//! `tools/handwritten-bench` measures both.

use std::io::{BufRead, BufReader, Read, Write};
use std::path::Path;

/// Writes a binary little-endian PLY with float x, y, z and uchar red, green, blue per point.
pub fn write_points(
    writer: &mut dyn Write,
    points_xyz: &[f32],
    colors: &[u8],
) -> std::io::Result<()> {
    let count = points_xyz.len() / 3;
    write!(
        writer,
        "ply\nformat binary_little_endian 1.0\ncomment core3d object map\nelement vertex {count}\nproperty float x\nproperty float y\nproperty float z\nproperty uchar red\nproperty uchar green\nproperty uchar blue\nend_header\n"
    )?;
    let mut record = [0u8; 15];
    for i in 0..count {
        for axis in 0..3 {
            record[4 * axis..4 * axis + 4].copy_from_slice(&points_xyz[3 * i + axis].to_le_bytes());
        }
        record[12..15].copy_from_slice(&colors[3 * i..3 * i + 3]);
        writer.write_all(&record)?;
    }
    Ok(())
}

/// Like [`write_points`], with an int `object_id` per point (the object's `id` in
/// `objects.json`), so that any tool can score or colour the map per object.
pub fn write_object_points(
    writer: &mut dyn Write,
    points_xyz: &[f32],
    colors: &[u8],
    object_ids: &[u32],
) -> std::io::Result<()> {
    let count = points_xyz.len() / 3;
    write!(
        writer,
        "ply\nformat binary_little_endian 1.0\ncomment core3d object map\nelement vertex {count}\nproperty float x\nproperty float y\nproperty float z\nproperty uchar red\nproperty uchar green\nproperty uchar blue\nproperty int object_id\nend_header\n"
    )?;
    let mut record = [0u8; 19];
    for i in 0..count {
        for axis in 0..3 {
            record[4 * axis..4 * axis + 4].copy_from_slice(&points_xyz[3 * i + axis].to_le_bytes());
        }
        record[12..15].copy_from_slice(&colors[3 * i..3 * i + 3]);
        let id = object_ids.get(i).map_or(-1, |&id| id as i32);
        record[15..19].copy_from_slice(&id.to_le_bytes());
        writer.write_all(&record)?;
    }
    Ok(())
}

/// Vertices (and faces, triangulated) of a PLY file.
#[derive(Clone, Debug, Default)]
pub struct PlyData {
    pub vertices: Vec<[f32; 3]>,
    pub colors: Vec<[u8; 3]>,
    pub triangles: Vec<[u32; 3]>,
    /// Each face's vertex indices, as written.
    pub faces: Vec<Vec<u32>>,
    /// Requested extra scalar vertex properties, by name.
    pub vertex_properties: std::collections::HashMap<String, Vec<f64>>,
    /// Every scalar face property, by name.
    pub face_properties: std::collections::HashMap<String, Vec<f64>>,
}

#[derive(Debug, thiserror::Error)]
#[error("{path}: {message}")]
pub struct PlyError {
    pub path: String,
    pub message: String,
}

#[derive(Clone, Copy, Debug, PartialEq)]
enum Scalar {
    I8,
    U8,
    I16,
    U16,
    I32,
    U32,
    F32,
    F64,
}

impl Scalar {
    fn parse(name: &str) -> Option<Self> {
        Some(match name {
            "char" | "int8" => Scalar::I8,
            "uchar" | "uint8" => Scalar::U8,
            "short" | "int16" => Scalar::I16,
            "ushort" | "uint16" => Scalar::U16,
            "int" | "int32" => Scalar::I32,
            "uint" | "uint32" => Scalar::U32,
            "float" | "float32" => Scalar::F32,
            "double" | "float64" => Scalar::F64,
            _ => return None,
        })
    }

    fn size(self) -> usize {
        match self {
            Scalar::I8 | Scalar::U8 => 1,
            Scalar::I16 | Scalar::U16 => 2,
            Scalar::I32 | Scalar::U32 | Scalar::F32 => 4,
            Scalar::F64 => 8,
        }
    }

    fn read_binary(self, bytes: &[u8]) -> f64 {
        let mut raw = [0u8; 8];
        raw[..self.size()].copy_from_slice(&bytes[..self.size()]);
        match self {
            Scalar::I8 => raw[0] as i8 as f64,
            Scalar::U8 => raw[0] as f64,
            Scalar::I16 => i16::from_le_bytes([raw[0], raw[1]]) as f64,
            Scalar::U16 => u16::from_le_bytes([raw[0], raw[1]]) as f64,
            Scalar::I32 => i32::from_le_bytes([raw[0], raw[1], raw[2], raw[3]]) as f64,
            Scalar::U32 => u32::from_le_bytes([raw[0], raw[1], raw[2], raw[3]]) as f64,
            Scalar::F32 => f32::from_le_bytes([raw[0], raw[1], raw[2], raw[3]]) as f64,
            Scalar::F64 => f64::from_le_bytes(raw),
        }
    }
}

#[derive(Debug)]
enum Property {
    Scalar(String, Scalar),
    List(String, Scalar, Scalar),
}

#[derive(Debug)]
struct Element {
    name: String,
    count: usize,
    properties: Vec<Property>,
}

/// Reads the vertices, vertex colours and faces of a PLY file.
pub fn read_ply(path: &Path) -> Result<PlyData, PlyError> {
    read_ply_with(path, &[])
}

/// Like [`read_ply`], also keeping the named scalar vertex properties.
pub fn read_ply_with(path: &Path, vertex_extras: &[&str]) -> Result<PlyData, PlyError> {
    let fail = |message: String| PlyError {
        path: path.display().to_string(),
        message,
    };
    let file = std::fs::File::open(path).map_err(|e| fail(e.to_string()))?;
    let mut reader = BufReader::new(file);
    let mut line = String::new();
    let mut elements: Vec<Element> = Vec::new();
    let mut binary = false;
    let mut first = true;
    loop {
        line.clear();
        if reader
            .read_line(&mut line)
            .map_err(|e| fail(e.to_string()))?
            == 0
        {
            return Err(fail("header has no end_header".into()));
        }
        let words: Vec<&str> = line.split_whitespace().collect();
        if first {
            if words != ["ply"] {
                return Err(fail("not a PLY file".into()));
            }
            first = false;
            continue;
        }
        match words.as_slice() {
            ["format", "binary_little_endian", _] => binary = true,
            ["format", "ascii", _] => binary = false,
            ["format", other, _] => return Err(fail(format!("unsupported PLY format {other}"))),
            ["element", name, count] => elements.push(Element {
                name: name.to_string(),
                count: count
                    .parse()
                    .map_err(|_| fail(format!("bad element count {count}")))?,
                properties: Vec::new(),
            }),
            ["property", "list", count_type, item_type, name] => {
                let element = elements
                    .last_mut()
                    .ok_or_else(|| fail("property before element".into()))?;
                let count_type = Scalar::parse(count_type)
                    .ok_or_else(|| fail(format!("unknown type {count_type}")))?;
                let item_type = Scalar::parse(item_type)
                    .ok_or_else(|| fail(format!("unknown type {item_type}")))?;
                element
                    .properties
                    .push(Property::List(name.to_string(), count_type, item_type));
            }
            ["property", kind, name] => {
                let element = elements
                    .last_mut()
                    .ok_or_else(|| fail("property before element".into()))?;
                let kind =
                    Scalar::parse(kind).ok_or_else(|| fail(format!("unknown type {kind}")))?;
                element
                    .properties
                    .push(Property::Scalar(name.to_string(), kind));
            }
            ["end_header"] => break,
            _ => {}
        }
    }
    let mut data = PlyData::default();
    let mut body = Vec::new();
    reader
        .read_to_end(&mut body)
        .map_err(|e| fail(e.to_string()))?;
    let mut cursor = Cursor {
        bytes: &body,
        position: 0,
        tokens: if binary {
            Vec::new()
        } else {
            String::from_utf8_lossy(&body)
                .split_whitespace()
                .map(str::to_string)
                .collect()
        },
        binary,
    };
    for element in &elements {
        for _ in 0..element.count {
            let mut xyz = [0.0f32; 3];
            let mut rgb = [0u8; 3];
            let mut has_rgb = false;
            for property in &element.properties {
                match property {
                    Property::Scalar(name, kind) => {
                        let value = cursor
                            .next(*kind)
                            .ok_or_else(|| fail("file ends early".into()))?;
                        match name.as_str() {
                            "x" => xyz[0] = value as f32,
                            "y" => xyz[1] = value as f32,
                            "z" => xyz[2] = value as f32,
                            "red" => {
                                rgb[0] = value as u8;
                                has_rgb = true;
                            }
                            "green" => rgb[1] = value as u8,
                            "blue" => rgb[2] = value as u8,
                            other if element.name == "vertex" && vertex_extras.contains(&other) => {
                                data.vertex_properties
                                    .entry(other.to_string())
                                    .or_default()
                                    .push(value);
                            }
                            other if element.name == "face" => {
                                data.face_properties
                                    .entry(other.to_string())
                                    .or_default()
                                    .push(value);
                            }
                            _ => {}
                        }
                    }
                    Property::List(name, count_type, item_type) => {
                        let count = cursor
                            .next(*count_type)
                            .ok_or_else(|| fail("file ends early".into()))?
                            as usize;
                        let mut items = Vec::with_capacity(count);
                        for _ in 0..count {
                            items.push(
                                cursor
                                    .next(*item_type)
                                    .ok_or_else(|| fail("file ends early".into()))?
                                    as u32,
                            );
                        }
                        if element.name == "face"
                            && (name == "vertex_indices" || name == "vertex_index")
                        {
                            for k in 1..items.len().saturating_sub(1) {
                                data.triangles.push([items[0], items[k], items[k + 1]]);
                            }
                            data.faces.push(items);
                        }
                    }
                }
            }
            if element.name == "vertex" {
                data.vertices.push(xyz);
                if has_rgb {
                    data.colors.push(rgb);
                }
            }
        }
    }
    let vertex_count = data.vertices.len() as u32;
    if data.triangles.iter().flatten().any(|&v| v >= vertex_count) {
        return Err(fail("a face refers to a missing vertex".into()));
    }
    Ok(data)
}

struct Cursor<'a> {
    bytes: &'a [u8],
    position: usize,
    tokens: Vec<String>,
    binary: bool,
}

impl Cursor<'_> {
    fn next(&mut self, kind: Scalar) -> Option<f64> {
        if self.binary {
            let end = self.position + kind.size();
            let value = kind.read_binary(self.bytes.get(self.position..end)?);
            self.position = end;
            Some(value)
        } else {
            let token = self.tokens.get(self.position)?;
            self.position += 1;
            token.parse().ok()
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn written_points_read_back() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("cloud.ply");
        let points = [1.0, 2.0, 3.0, -4.5, 0.25, 8.0];
        let colors = [255, 0, 10, 1, 2, 3];
        let mut file = std::fs::File::create(&path).unwrap();
        write_points(&mut file, &points, &colors).unwrap();
        drop(file);
        let data = read_ply(&path).unwrap();
        assert_eq!(data.vertices, vec![[1.0, 2.0, 3.0], [-4.5, 0.25, 8.0]]);
        assert_eq!(data.colors, vec![[255, 0, 10], [1, 2, 3]]);
        // Header (226 bytes) plus 15 bytes per point.
        let size = std::fs::metadata(&path).unwrap().len();
        let header = std::fs::read(&path)
            .unwrap()
            .windows(11)
            .position(|w| w == b"end_header\n")
            .unwrap()
            + 11;
        assert_eq!(size as usize, header + 30);
    }

    #[test]
    fn object_ids_read_back_as_a_vertex_property() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("map.ply");
        let points = [1.0, 2.0, 3.0, -4.5, 0.25, 8.0, 0.0, 0.0, 1.0];
        let colors = [255, 0, 10, 1, 2, 3, 4, 5, 6];
        let mut file = std::fs::File::create(&path).unwrap();
        write_object_points(&mut file, &points, &colors, &[7, 7, 40_000]).unwrap();
        drop(file);
        let data = read_ply_with(&path, &["object_id"]).unwrap();
        assert_eq!(data.vertices[2], [0.0, 0.0, 1.0]);
        assert_eq!(data.colors[1], [1, 2, 3]);
        assert_eq!(
            data.vertex_properties["object_id"],
            vec![7.0, 7.0, 40_000.0]
        );
    }

    #[test]
    fn ascii_faces_are_triangulated() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("quad.ply");
        std::fs::write(
            &path,
            "ply\nformat ascii 1.0\nelement vertex 4\nproperty float x\nproperty float y\nproperty float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n1 0 0\n1 1 0\n0 1 0\n4 0 1 2 3\n",
        )
        .unwrap();
        let data = read_ply(&path).unwrap();
        assert_eq!(data.vertices.len(), 4);
        assert_eq!(data.triangles, vec![[0, 1, 2], [0, 2, 3]]);
    }

    #[test]
    fn truncated_files_are_errors() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("short.ply");
        std::fs::write(
            &path,
            "ply\nformat ascii 1.0\nelement vertex 2\nproperty float x\nend_header\n1\n",
        )
        .unwrap();
        let error = read_ply(&path).unwrap_err();
        assert!(error.to_string().contains("ends early"), "{error}");
    }
}
