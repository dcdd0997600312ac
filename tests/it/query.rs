//! Retrieval: the Sr3D+ protocol with the oracle map, `core3d query` on a fused map, and bad
//! input of every kind.

use crate::common;

use core3d::eval::sr3d::{evaluate, read_scene_objects, MapSource};
use core3d_query::map_view::normalise_label;
use core3d_query::{parse, Resolver, ResolverConfig};
use std::path::Path;

fn sr3d() -> std::path::PathBuf {
    common::root().join("tests/data/sr3d-plus")
}

use crate::common::run_core3d as core3d;

#[test]
fn the_parser_reads_every_shared_sr3d_query() {
    let mut count = 0;
    for entry in std::fs::read_dir(sr3d().join("queries")).unwrap() {
        let path = entry.unwrap().path();
        let scene = path
            .file_name()
            .unwrap()
            .to_string_lossy()
            .replace("_annotation.json", "");
        let objects = read_scene_objects(
            &sr3d()
                .join("scenes")
                .join(format!("{scene}_scene_description_unaligned.json")),
        )
        .unwrap();
        let queries: Vec<serde_json::Value> =
            serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
        for query in queries {
            let utterance = query["utterance"].as_str().unwrap();
            let parsed = parse::parse(utterance).unwrap_or_else(|e| panic!("{e}"));
            let target = objects
                .iter()
                .find(|o| o.id as u64 == query["target_id"].as_u64().unwrap())
                .unwrap();
            assert_eq!(
                parsed.target.name,
                normalise_label(&target.object_tag),
                "{utterance}"
            );
            assert!(!parsed.anchors.is_empty(), "{utterance}");
            count += 1;
        }
    }
    assert_eq!(count, 239);
}

/// `eval sr3d --oracle` on `queries` and `scenes`, with the default resolver but for
/// `box_walls`.
fn oracle_report_of(
    queries: &Path,
    scenes: &Path,
    box_walls: bool,
) -> core3d::eval::sr3d::Sr3dReport {
    let resolver = Resolver::new(ResolverConfig {
        box_walls,
        ..ResolverConfig::default()
    });
    evaluate(queries, scenes, &MapSource::Oracle, &resolver, |_, _| {}).unwrap()
}

/// `eval sr3d --oracle` with the default resolver on the queries in `queries`, printed.
fn oracle_report(queries: &Path) -> core3d::eval::sr3d::Sr3dReport {
    let report = oracle_report_of(queries, &sr3d().join("scenes"), true);
    println!("{}", core3d::eval::sr3d::format_report(&report));
    report
}

#[test]
fn oracle_sr3d_accuracy_is_at_least_95_percent() {
    let report = oracle_report(&sr3d().join("queries"));
    assert_eq!(report.overall.n, 239);
    assert_eq!(report.easy.n + report.hard.n, 239);
    assert_eq!(report.view_dep.n + report.view_indep.n, 239);
    assert!(
        report.overall.a_025 >= 95.0,
        "A@0.25 = {}",
        report.overall.a_025
    );
    assert!(report.overall.a_01 >= report.overall.a_025);
    // A floor, not a target: these 39 view-dependent queries (33 of them in scene0046) are
    // never tuned on. The resolver's view-dependent rules are measured on generated rooms
    // (`eval sr3d --synth-seeds`, docs/sr3d-synth.md; `generated_rooms_hold_...` below).
    assert!(
        report.view_dep.a_025 >= 90.0,
        "view-dependent A@0.25 = {}",
        report.view_dep.a_025
    );
    for relation in [
        "closest",
        "farthest",
        "between",
        "above",
        "below",
        "left",
        "right",
        "front",
        "back",
        "supporting",
    ] {
        assert!(report.by_relation.contains_key(relation), "{relation}");
    }
}

/// The oracle map (boxes only) of a scene description file.
fn oracle_map_of(description: &Path) -> core3d_api::ObjectMap {
    core3d::eval::sr3d::oracle_map(&read_scene_objects(description).unwrap())
}

fn shared_scene(name: &str) -> core3d_api::ObjectMap {
    oracle_map_of(&sr3d().join(format!("scenes/{name}_scene_description_unaligned.json")))
}

#[test]
fn the_oracle_maps_read_their_wall_directions() {
    // The shared scenes are ScanNet's unaligned scans: their rooms stand turned. With its
    // walls turned back by the reading, every long wall box of scene0046 shrinks to a slab
    // under 0.1 m thick (scene0046's 4.98 x 2.27 m wall 20 is a 5.48 m wall at 24.5
    // degrees), and likewise for scene0030 at -11 and scene0086 at -35 (55 modulo 90).
    // scene0011's walls read about 4-6 degrees, under the 8 degrees below which a box says
    // nothing, so it reads 0.
    let expected = [
        ("scene0011_00", 0.0, 0.0),
        ("scene0030_00", -14.0, -8.0),
        ("scene0046_00", 21.0, 28.0),
        ("scene0086_00", -39.0, -31.0),
    ];
    for (name, low, high) in expected {
        let map = shared_scene(name);
        let reading = core3d_query::wall_boxes::read_wall_boxes(&map);
        println!("{name}: {reading:?}");
        assert!(
            (low..=high).contains(&reading.yaw),
            "{name}: wall yaw {} not in [{low}, {high}]: {reading:?}",
            reading.yaw
        );
        assert_eq!(
            core3d_query::walls::wall_yaw_reading_boxes(&map),
            reading.yaw
        );
    }
}

#[test]
fn a_vanishing_turn_gives_the_axis_aligned_fronts_on_the_shared_maps() {
    // The front search of a turned room runs in the room's frame. It once turned each box
    // into the box of its turned box (fatter than the wall it holds) and so dropped the
    // slab reading of walls: at a turn of 0.001 degrees scene0046's view-dependent A@0.25
    // fell from 97.0 to 81.8 while the axis-aligned search gave 97.0. A turn that vanishes
    // must give the axis-aligned front for every object of every shared scene.
    use core3d_query::map_view::Scene;
    use core3d_query::orientation::geometric_front;
    let mut checked = 0;
    for name in [
        "scene0011_00",
        "scene0030_00",
        "scene0046_00",
        "scene0086_00",
    ] {
        let scene = Scene::from_map(&shared_scene(name));
        for anchor in &scene.objects {
            let aligned = geometric_front(anchor, &scene, 0.0);
            for turn in [0.001f32, -0.001] {
                let front = geometric_front(anchor, &scene, turn);
                let agreement = front[0] * aligned[0] + front[1] * aligned[1];
                assert!(
                    agreement > 0.999,
                    "{name} object {} ({:?}): {front:?} at {turn}, {aligned:?} at 0",
                    anchor.id,
                    anchor.label
                );
            }
            checked += 1;
        }
    }
    assert_eq!(checked, 33 + 90 + 57 + 30);
}

#[test]
fn eval_writes_the_fixed_json_shape() {
    let dir = tempfile::tempdir().unwrap();
    let json = dir.path().join("sr3d.json");
    let queries = sr3d().join("queries");
    let scenes = sr3d().join("scenes");
    let (code, stdout, stderr) = core3d(&[
        "eval",
        "sr3d",
        "--queries",
        queries.to_str().unwrap(),
        "--scenes",
        scenes.to_str().unwrap(),
        "--oracle",
        "--json",
        json.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{stderr}");
    assert!(
        stdout.contains("overall") && stdout.contains("view-dependent"),
        "{stdout}"
    );
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    for key in ["overall", "easy", "hard", "view_dep", "view_indep"] {
        let subset = &report[key];
        assert!(
            subset["n"].is_u64() && subset["A@0.1"].is_f64() && subset["A@0.25"].is_f64(),
            "{key}: {subset}"
        );
    }
    assert_eq!(report["overall"]["n"], 239);
    // The file holds the numbers of the protocol, not just their shape: the same run in
    // process gives the same accuracies.
    let expected = evaluate(
        &queries,
        &scenes,
        &MapSource::Oracle,
        &Resolver::new(ResolverConfig::default()),
        |_, _| {},
    )
    .unwrap();
    let close = |value: &serde_json::Value, expected: f64| {
        (value.as_f64().unwrap() - expected).abs() < 1e-9
    };
    assert!(close(&report["overall"]["A@0.25"], expected.overall.a_025));
    assert!(close(&report["view_dep"]["A@0.1"], expected.view_dep.a_01));
    let closest = &expected.by_relation["closest"];
    assert!(close(
        &report["by_relation"]["closest"]["A@0.25"],
        closest.a_025
    ));
    assert_eq!(report["by_relation"]["closest"]["n"], closest.n as u64);
}

#[test]
fn query_answers_on_the_fused_geometric_map() {
    let out = tempfile::tempdir().unwrap();
    let (code, _, stderr) = core3d(&[
        "run",
        "graphs/geometric.yaml",
        "-q",
        "--out",
        out.path().to_str().unwrap(),
        "--set",
        "masks.stride=4",
    ]);
    assert_eq!(code, 0, "{stderr}");
    let (code, stdout, stderr) = core3d(&[
        "query",
        out.path().to_str().unwrap(),
        "the chair that is closest to the table",
    ]);
    assert_eq!(code, 0, "{stderr}");
    let text = stdout.clone();
    assert!(stdout.starts_with("answer: object "), "{stdout}");
    assert!(
        stdout.contains("parse (deterministic): target `chair`, relation closest, anchors [table]"),
        "{stdout}"
    );
    assert!(stdout.contains("candidates for `chair`"));
    assert!(stdout.contains("every object is a candidate"), "{stdout}");
    let (code, stdout, _) = core3d(&[
        "query",
        out.path().to_str().unwrap(),
        "the chair that is closest to the table",
        "--json",
    ]);
    assert_eq!(code, 0);
    let answer: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    // The text and the JSON name the same object, and it heads the ranking.
    let id = answer["object"]["id"].as_u64().unwrap();
    assert!(text.starts_with(&format!("answer: object {id}")), "{text}");
    assert_eq!(
        answer["trace"]["choice"]["ranking"][0]["id"], id,
        "{answer}"
    );
    assert_eq!(answer["trace"]["parse"]["source"], "deterministic");
    assert!(
        answer["trace"]["choice"]["ranking"]
            .as_array()
            .unwrap()
            .len()
            > 1
    );
}

#[test]
fn the_query_graph_writes_answers() {
    let out = tempfile::tempdir().unwrap();
    let (code, _, stderr) = core3d(&[
        "run",
        "graphs/query.yaml",
        "-q",
        "--out",
        out.path().to_str().unwrap(),
        "--set",
        "masks.stride=4",
    ]);
    assert_eq!(code, 0, "{stderr}");
    assert!(stderr.contains("done: 4 frames"), "{stderr}");
    let answers = std::fs::read_to_string(out.path().join("answers.jsonl")).unwrap();
    let lines: Vec<serde_json::Value> = answers
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(lines.len(), 2);
    assert!(lines[0]["object_id"].is_u64());
    assert_eq!(lines[0]["trace"]["parse"]["parsed"]["relation"], "closest");
}

fn copy_sr3d(dir: &Path) -> (std::path::PathBuf, std::path::PathBuf) {
    common::copy_tree(&sr3d(), &dir.join("sr3d"));
    (dir.join("sr3d/queries"), dir.join("sr3d/scenes"))
}

fn eval(queries: &Path, scenes: &Path, extra: &[&str]) -> (i32, String) {
    let mut args = vec![
        "eval",
        "sr3d",
        "--queries",
        queries.to_str().unwrap(),
        "--scenes",
        scenes.to_str().unwrap(),
    ];
    args.extend_from_slice(extra);
    let (code, _, stderr) = core3d(&args);
    (code, stderr)
}

#[test]
fn eval_bad_input_is_reported() {
    let dir = tempfile::tempdir().unwrap();
    let (queries, scenes) = copy_sr3d(dir.path());

    let (code, stderr) = eval(&dir.path().join("missing"), &scenes, &["--oracle"]);
    assert_eq!(code, 1);
    assert!(stderr.contains("missing: No such file"), "{stderr}");

    let (code, stderr) = eval(&queries, &scenes, &[]);
    assert_eq!(code, 1);
    assert!(
        stderr.contains("give either --map DIR or --oracle"),
        "{stderr}"
    );

    std::fs::write(
        scenes.join("scene0030_00_scene_description_unaligned.json"),
        "[{\"id\": 1,",
    )
    .unwrap();
    let (code, stderr) = eval(&queries, &scenes, &["--oracle"]);
    assert_eq!(code, 1);
    assert!(
        stderr.contains("scene0030_00_scene_description_unaligned.json: malformed JSON"),
        "{stderr}"
    );

    std::fs::write(
        scenes.join("scene0030_00_scene_description_unaligned.json"),
        "[{\"id\": 1, \"bbox_center\": [0,0,0], \"bbox_extent\": [1,1,1], \"object_tag\": \" \"}]",
    )
    .unwrap();
    let (code, stderr) = eval(&queries, &scenes, &["--oracle"]);
    assert_eq!(code, 1);
    assert!(
        stderr.contains("object 1 has an empty object_tag"),
        "{stderr}"
    );

    std::fs::write(
        scenes.join("scene0030_00_scene_description_unaligned.json"),
        "[{\"id\": 1, \"bbox_center\": [0,0,0], \"bbox_extent\": [1,1,1], \"object_tag\": \"chair\"}]",
    )
    .unwrap();
    let (code, stderr) = eval(&queries, &scenes, &["--oracle"]);
    assert_eq!(code, 1);
    assert!(
        stderr.contains("scene0030_00_annotation.json: query 0 targets object"),
        "{stderr}"
    );
}

#[test]
fn query_bad_input_is_reported() {
    let dir = tempfile::tempdir().unwrap();
    let (code, _, stderr) = core3d(&["query", dir.path().to_str().unwrap(), "the chair"]);
    assert_eq!(code, 1);
    assert!(stderr.contains("map.c3d"), "{stderr}");

    std::fs::write(dir.path().join("map.c3d"), b"garbage").unwrap();
    let (code, _, stderr) = core3d(&["query", dir.path().to_str().unwrap(), "the chair"]);
    assert_eq!(code, 1);
    assert!(stderr.contains("not a core3d message"), "{stderr}");

    core3d_operators::map_writer::write_map(dir.path(), &core3d_api::ObjectMap::default()).unwrap();
    let (code, _, stderr) = core3d(&["query", dir.path().to_str().unwrap(), "the chair"]);
    assert_eq!(code, 1);
    assert!(stderr.contains("the map has no objects"), "{stderr}");

    let (code, _, stderr) = core3d(&[
        "query",
        dir.path().to_str().unwrap(),
        "the chair",
        "--set",
        "top_k=0",
    ]);
    assert_eq!(code, 1);
    assert!(stderr.contains("top_k must be at least 1"), "{stderr}");
    let (code, _, stderr) = core3d(&[
        "query",
        dir.path().to_str().unwrap(),
        "the chair",
        "--set",
        "parser=llm",
    ]);
    assert_eq!(code, 1);
    assert!(stderr.contains("needs llm.base_url"), "{stderr}");
}

#[test]
fn an_unknown_object_tag_gives_no_answer_with_a_reason() {
    use core3d_query::map_view::{box_object, map_from_boxes};
    let dir = tempfile::tempdir().unwrap();
    let map = map_from_boxes(&[
        box_object(0, "table", [0.0, 0.0, 0.4], [1.0, 1.0, 0.8]),
        box_object(1, "chair", [1.0, 0.0, 0.5], [0.5, 0.5, 1.0]),
    ]);
    core3d_operators::map_writer::write_map(dir.path(), &map).unwrap();
    let (code, stdout, _) = core3d(&[
        "query",
        dir.path().to_str().unwrap(),
        "the sofa that is near the table",
    ]);
    assert_eq!(code, 1);
    assert!(stdout.starts_with("answer: none"), "{stdout}");
    assert!(stdout.contains("no object matches `sofa`"), "{stdout}");
    let (code, stdout, _) = core3d(&[
        "query",
        dir.path().to_str().unwrap(),
        "the chair that is near the lamp",
    ]);
    assert_eq!(code, 0);
    assert!(
        stdout.contains("no object matches anchor `lamp`"),
        "{stdout}"
    );
}

/// Writes the Sr3D scene descriptions in `from` into `to`, each room turned by `yaw` degrees
/// about the origin: every box centre turned, every box the axis-aligned box of its turned
/// footprint (what a scan of the turned room would give).
fn turn_scene_descriptions(from: &Path, to: &Path, yaw: f32) {
    let (sin, cos) = yaw.to_radians().sin_cos();
    std::fs::create_dir_all(to).unwrap();
    for entry in std::fs::read_dir(from).unwrap() {
        let path = entry.unwrap().path();
        let mut objects: Vec<serde_json::Value> =
            serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
        for object in &mut objects {
            let read = |key: &str| -> Vec<f32> {
                object[key]
                    .as_array()
                    .unwrap()
                    .iter()
                    .map(|v| v.as_f64().unwrap() as f32)
                    .collect()
            };
            let (c, e) = (read("bbox_center"), read("bbox_extent"));
            object["bbox_center"] =
                serde_json::json!([c[0] * cos - c[1] * sin, c[0] * sin + c[1] * cos, c[2]]);
            object["bbox_extent"] = serde_json::json!([
                e[0] * cos.abs() + e[1] * sin.abs(),
                e[0] * sin.abs() + e[1] * cos.abs(),
                e[2]
            ]);
        }
        let name = path.file_name().unwrap();
        std::fs::write(to.join(name), serde_json::to_string(&objects).unwrap()).unwrap();
    }
}

#[test]
fn turned_synthetic_oracle_rooms_answer_like_the_axis_aligned_one() {
    // A synthetic room (constructed fronts, exact boxes) turned by +-30, 20 and -15 degrees:
    // its oracle map must read the turn from its wall boxes, and the view-dependent queries
    // must hold up. Read as axis-aligned instead (`box_walls=false`) seed 1 turned by 30
    // falls to 25% view-dependent; with the earlier turned front search it gave 46%.
    for seed in [1, 3] {
        let dir = tempfile::tempdir().unwrap();
        common::tiny_synth_room(dir.path(), seed);
        let queries = dir.path().join("sr3d/queries");
        let aligned = oracle_report_of(&queries, &dir.path().join("sr3d/scenes"), true);
        assert!(aligned.view_dep.n >= 20, "seed {seed}");
        // Reading the turn must matter: in some turned room the axis-aligned reading is
        // clearly worse.
        let mut largest_gain = f64::NEG_INFINITY;
        for yaw in [30.0f32, -30.0, 20.0, -15.0] {
            let scenes = dir.path().join(format!("turned{yaw}"));
            turn_scene_descriptions(&dir.path().join("sr3d/scenes"), &scenes, yaw);
            let scene_file = std::fs::read_dir(&scenes).unwrap().next().unwrap().unwrap();
            let map = oracle_map_of(&scene_file.path());
            let read = core3d_query::walls::wall_yaw_reading_boxes(&map);
            assert!(
                (read - yaw).abs() <= 3.0,
                "seed {seed}: turned {yaw}, read {read}"
            );
            let turned = oracle_report_of(&queries, &scenes, true);
            let unturned = oracle_report_of(&queries, &scenes, false).view_dep.a_025;
            println!(
                "seed {seed} turned {yaw}: view-dependent {} (axis-aligned room {}), read as axis-aligned {unturned}",
                turned.view_dep.a_025,
                aligned.view_dep.a_025,
            );
            largest_gain = largest_gain.max(turned.view_dep.a_025 - unturned);
            assert!(
                turned.view_dep.a_025 >= aligned.view_dep.a_025 - 5.0,
                "seed {seed} turned {yaw}: view-dependent {} against {}",
                turned.view_dep.a_025,
                aligned.view_dep.a_025
            );
        }
        assert!(largest_gain >= 10.0, "seed {seed}: gain {largest_gain}");
    }
}
