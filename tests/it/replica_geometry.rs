//! Acceptance: the fused map of the 4 bundled Replica office0 frames lies on the scene's mesh.

use crate::common;

use crate::common::mesh_distance::MeshIndex;
use core3d::graph::{parse_graph_file, validate};
use core3d_operators::map_writer::ply::read_ply;

#[test]
fn fused_replica_map_lies_on_the_mesh() {
    let out = tempfile::tempdir().unwrap();
    let registry = core3d::builtin::registry();
    let mut spec = parse_graph_file(&common::root().join("graphs/geometric.yaml")).unwrap();
    core3d::graph::apply_input_path(
        &mut spec,
        &registry,
        common::replica_sample().to_str().unwrap(),
    )
    .unwrap();
    let graph = validate(&spec, &registry).unwrap();
    assert_eq!(common::run_into(&graph, out.path()).frames, 4);

    let map = read_ply(&out.path().join("map.ply")).unwrap();
    let objects: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.path().join("objects.json")).unwrap())
            .unwrap();
    let object_count = objects["objects"].as_array().unwrap().len();
    assert!(
        map.vertices.len() >= 100_000,
        "{} points",
        map.vertices.len()
    );
    assert!(object_count >= 10, "{object_count} objects");

    let mesh = read_ply(&common::replica_sample().join("office0_mesh.ply")).unwrap();
    assert_eq!(mesh.triangles.len(), 50_000);
    let index = MeshIndex::new(mesh.vertices, mesh.triangles, 0.1, 0.1);
    // The check can fail: the same map shifted by 5 cm is far from the mesh.
    let mut shifted: Vec<f32> = map
        .vertices
        .iter()
        .map(|&[x, y, z]| index.distance([x + 0.05, y - 0.03, z + 0.04]))
        .collect();
    shifted.sort_by(f32::total_cmp);
    assert!(
        shifted[shifted.len() / 2] > 0.02,
        "shifted median {}",
        shifted[shifted.len() / 2]
    );

    let mut distances: Vec<f32> = map.vertices.iter().map(|&p| index.distance(p)).collect();
    distances.sort_by(f32::total_cmp);
    let median = distances[distances.len() / 2];
    let p90 = distances[distances.len() * 9 / 10];
    println!(
        "{} points, {object_count} objects: median {:.2} cm, p90 {:.2} cm",
        distances.len(),
        median * 100.0,
        p90 * 100.0
    );
    assert!(median <= 0.02, "median {median} m");
    assert!(p90 <= 0.05, "p90 {p90} m");
}
