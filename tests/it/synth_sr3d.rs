//! The Sr3D synthetic layout (docs/sr3d-synth.md): deterministic, the default layout's bytes
//! unchanged, and `eval sr3d --synth-seeds` end to end on a few rooms, with box-only and
//! with points oracle maps.

use std::path::Path;

use crate::common::run_core3d as core3d;
use crate::synthetic::{seed_twice_and_another, synth_in_layout};

/// FNV-1a, 64 bits: a pin that does not depend on the standard library's hasher.
fn fnv1a(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325, |h, &b| {
        (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3)
    })
}

fn read(dir: &Path, name: &str) -> Vec<u8> {
    std::fs::read(dir.join(name)).unwrap_or_else(|e| panic!("{name}: {e}"))
}

/// Seed 5 of the default layout, as written before the Sr3D layout existed: its files byte for
/// byte, its depth and instance images pixel for pixel (the colour JPEG is left out: its
/// encoder belongs to the image crate).
#[test]
fn the_default_layout_is_unchanged() {
    let dir = tempfile::tempdir().unwrap();
    synth_in_layout(dir.path(), "5", "3", Some(("64", "48")), None);
    for (name, pinned) in [
        ("cam_params.json", 0xd219_4c76_ed9d_d1e8u64),
        ("gt/classes.json", 0x29a4_047f_09e0_08aa),
        ("gt/instances.json", 0x4eec_5f79_f906_c5f2),
        ("gt/points.ply", 0x43ac_65ee_10f0_047a),
        (
            "sr3d/queries/synth0005_00_annotation.json",
            0x3290_dbef_f777_8c43,
        ),
        (
            "sr3d/scenes/synth0005_00_scene_description_unaligned.json",
            0xef6e_2875_beb2_8ce6,
        ),
        ("traj.txt", 0xbfd6_f23b_1016_3223),
    ] {
        assert_eq!(fnv1a(&read(dir.path(), name)), pinned, "{name} changed");
    }
    // The rendered depth and labels by their decoded pixels (the ray caster's output, whatever
    // the PNG encoder does); pinned when the ray caster learned oriented boxes, after the old
    // and new renderers were compared bit for bit on 12 rooms of each layout.
    for (name, pinned) in [
        ("results/depth000001.png", 0x63a1_5ca0_1baa_cab8u64),
        ("labels/instance000001.png", 0xa9b9_744a_6bfc_725d),
    ] {
        let pixels = image::open(dir.path().join(name))
            .unwrap_or_else(|e| panic!("{name}: {e}"))
            .to_luma16()
            .into_raw();
        let bytes: Vec<u8> = pixels.iter().flat_map(|v| v.to_le_bytes()).collect();
        assert_eq!(fnv1a(&bytes), pinned, "{name}: {:#x}", fnv1a(&bytes));
    }
}

#[test]
fn the_sr3d_layout_is_deterministic_and_records_fronts() {
    let dir = tempfile::tempdir().unwrap();
    let [a, b, c] = seed_twice_and_another(dir.path(), "7", "8", Some("sr3d"));
    let scene = "sr3d/scenes/sr3d0007_00_scene_description_unaligned.json";
    for name in [
        "results/frame000002.jpg",
        "results/depth000002.png",
        "labels/instance000002.png",
        "traj.txt",
        "gt/instances.json",
        "gt/points.ply",
        "sr3d/queries/sr3d0007_00_annotation.json",
        scene,
    ] {
        assert_eq!(read(&a, name), read(&b, name), "{name} differs");
    }
    assert_ne!(read(&a, "gt/instances.json"), read(&c, "gt/instances.json"));
    let objects: serde_json::Value = serde_json::from_slice(&read(&a, scene)).unwrap();
    let with_front: Vec<&serde_json::Value> = objects
        .as_array()
        .unwrap()
        .iter()
        .filter(|o| o.get("front").is_some())
        .collect();
    assert!(!with_front.is_empty());
    for o in with_front {
        let f = o["front"].as_array().unwrap();
        let (x, y) = (f[0].as_f64().unwrap(), f[1].as_f64().unwrap());
        assert!((x.hypot(y) - 1.0).abs() < 1e-4, "{o}");
    }
    // Something is seen: the depth image of a frame is not empty.
    let depth = image::open(a.join("results/depth000000.png"))
        .unwrap()
        .to_luma16();
    assert!(depth.pixels().filter(|p| p.0[0] > 0).count() > 64 * 48 / 2);
}

/// `core3d eval sr3d --synth-seeds SEEDS ORACLE --json ...`, which must succeed: its text
/// report and its JSON one.
fn eval_synth(seeds: &str, oracle: &str) -> (String, serde_json::Value) {
    let dir = tempfile::tempdir().unwrap();
    let json = dir.path().join("report.json");
    let (code, stdout, stderr) = core3d(&[
        "eval",
        "sr3d",
        "--synth-seeds",
        seeds,
        oracle,
        "--json",
        json.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{stderr}");
    let report = serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    (stdout, report)
}

/// The CI-sized run of the report command: a few rooms, every section of the report there.
#[test]
fn eval_sr3d_scores_generated_rooms() {
    let (stdout, report) = eval_synth("1000..1004", "--oracle");
    assert!(stdout.contains("view-dependent"), "{stdout}");
    assert!(stdout.contains("all anchors"), "{stdout}");
    assert_eq!(report["rooms"], 5);
    assert_eq!(report["seeds"], "1000..1004");
    assert_eq!(report["oracle"], "boxes");
    assert!(stdout.contains("oracle map: boxes"), "{stdout}");
    assert!(report["view_dep"]["n"].as_u64().unwrap() > 10, "{report}");
    assert!(report["view_indep"]["n"].as_u64().unwrap() > 10, "{report}");
    for side in ["left", "right"] {
        assert!(
            report["by_relation"][side]["n"].as_u64().unwrap() > 0,
            "{side}"
        );
    }
    assert!(
        report["front"]["overall"]["n"].as_u64().unwrap() > 5,
        "{report}"
    );
    assert!(report["front"]["by_class"].as_object().unwrap().len() >= 3);
    // Every object with a front is scored, the Sr3D anchors (unique classes) among them.
    let overall = &report["front"]["overall"];
    assert!(overall["unique"].as_u64().unwrap() > 0, "{report}");
    assert!(
        overall["unique"].as_u64() <= overall["n"].as_u64(),
        "{report}"
    );
}

/// The CI-sized run of the points mode: two rooms whose oracle objects carry points.
#[test]
fn eval_sr3d_scores_generated_rooms_with_points() {
    let (stdout, report) = eval_synth("1000..1001", "--oracle-points");
    assert!(stdout.contains("oracle map: points"), "{stdout}");
    assert!(stdout.contains("all anchors"), "{stdout}");
    assert_eq!(report["oracle"], "points");
    assert_eq!(report["rooms"], 2);
    assert!(report["view_dep"]["n"].as_u64().unwrap() > 5, "{report}");
    assert!(
        report["front"]["overall"]["n"].as_u64().unwrap() > 5,
        "{report}"
    );
    assert_eq!(report["front"]["overall"]["missing"], 0, "{report}");
}

/// A slice of the development seeds, so that CI catches a collapse of the view-dependent
/// rules; the numbers that are reported come from the report set (docs/sr3d-synth.md), which
/// nothing is tuned on. Floors a few points under what the slice gives (points 93.2, boxes 82.3
/// on 1000..1019 when written), not targets.
#[test]
fn generated_rooms_hold_their_view_dependent_accuracy() {
    for (oracle, floor) in [("--oracle-points", 88.0), ("--oracle", 77.0)] {
        let (_, report) = eval_synth("1000..1019", oracle);
        let accuracy = report["view_dep"]["A@0.25"].as_f64().unwrap();
        assert!(
            accuracy >= floor,
            "{oracle}: view-dependent A@0.25 {accuracy} < {floor}"
        );
        assert!(report["view_dep"]["n"].as_u64().unwrap() > 200, "{report}");
    }
}

/// In the points mode every object keeps its box and holds points inside it, a colour per
/// point and the voxels of those points at the map's voxel size.
#[test]
fn points_mode_objects_carry_points_and_voxels_inside_their_boxes() {
    use core3d::eval::sr3d_synth::{synth_oracle_map, OracleMode};
    use core3d_geometry::voxel;
    for seed in [1000, 5000] {
        let scene = core3d::synth::sr3d_scene(seed);
        let boxes = synth_oracle_map(&scene, OracleMode::Boxes);
        let map = synth_oracle_map(&scene, OracleMode::Points);
        assert_eq!(map.objects.len(), scene.objects.len());
        assert!(boxes
            .objects
            .iter()
            .all(|o| o.points.0.is_empty() && o.voxels.0.is_empty()));
        for (object, boxed) in map.objects.iter().zip(&boxes.objects) {
            let name = format!("seed {seed}, object {} ({:?})", object.id, object.label);
            assert_eq!(
                (object.id, object.bbox_min, object.bbox_max),
                (boxed.id, boxed.bbox_min, boxed.bbox_max),
                "{name}: the box changed"
            );
            let points: Vec<[f32; 3]> = object
                .points
                .0
                .chunks_exact(3)
                .map(|p| [p[0], p[1], p[2]])
                .collect();
            assert!(points.len() > 10, "{name}: {} points", points.len());
            assert_eq!(object.colors.len(), 3 * points.len(), "{name}");
            for p in &points {
                assert!(
                    (0..3).all(|k| object.bbox_min[k] <= p[k] && p[k] <= object.bbox_max[k]),
                    "{name}: {p:?} outside {:?}..{:?}",
                    object.bbox_min,
                    object.bbox_max
                );
            }
            let voxels: Vec<u64> = object
                .voxels
                .0
                .chunks_exact(3)
                .map(|v| voxel::pack([v[0], v[1], v[2]]))
                .collect();
            assert!(!voxels.is_empty(), "{name}");
            assert_eq!(object.voxels.0.len() % 3, 0, "{name}");
            assert_eq!(
                voxels,
                voxel::voxel_keys(&object.points.0, map.voxel_size),
                "{name}: the voxels are not those of the points"
            );
        }
    }
}

#[test]
fn bad_seed_ranges_name_the_flag() {
    for bad in ["5..2", "abc", "1..x"] {
        let (code, _, stderr) = core3d(&["eval", "sr3d", "--synth-seeds", bad, "--oracle"]);
        assert_eq!(code, 2, "{bad}: {stderr}");
        assert!(stderr.contains("--synth-seeds"), "{bad}: {stderr}");
        assert!(!stderr.contains("panicked"), "{bad}: {stderr}");
    }
    let (code, _, stderr) = core3d(&["eval", "sr3d", "--synth-seeds", "1..2"]);
    assert_eq!(code, 1);
    assert!(stderr.contains("--synth-seeds needs --oracle"), "{stderr}");
    let (code, _, stderr) = core3d(&["eval", "sr3d", "--oracle"]);
    assert_eq!(code, 2, "{stderr}");
    assert!(stderr.contains("--queries"), "{stderr}");
}

#[test]
fn bad_points_mode_flags_name_the_flags() {
    let dir = tempfile::tempdir().unwrap();
    let maps = dir.path().to_str().unwrap();
    for args in [
        &["--synth-seeds", "1..2", "--oracle-points", "--map", maps][..],
        &["--oracle-points", "--map", maps],
    ] {
        let (code, _, stderr) = core3d(&[&["eval", "sr3d"][..], args].concat());
        assert_eq!(code, 2, "{args:?}: {stderr}");
        assert!(stderr.contains("--oracle-points"), "{args:?}: {stderr}");
        assert!(stderr.contains("--map"), "{args:?}: {stderr}");
        assert!(!stderr.contains("panicked"), "{args:?}: {stderr}");
    }
    for args in [
        &["--oracle-points"][..],
        &["--oracle-points", "--queries", maps, "--scenes", maps],
    ] {
        let (code, _, stderr) = core3d(&[&["eval", "sr3d"][..], args].concat());
        assert_eq!(code, 1, "{args:?}: {stderr}");
        assert!(
            stderr.contains("--oracle-points needs --synth-seeds"),
            "{args:?}: {stderr}"
        );
        assert!(!stderr.contains("panicked"), "{args:?}: {stderr}");
    }
}
