//! The LLM and VLM paths of the resolver against a real HTTP stub on 127.0.0.1: good replies,
//! malformed ones, HTTP errors and timeouts.

mod support;

use core3d_api::{CameraView, F32Array, I32Array, Intrinsics, MapObject, ObjectMap};
use core3d_query::chat::{ChatConfig, MaxTokens};
use core3d_query::map_view::{box_object, map_from_boxes, SceneObject, TextEmbedder};
use core3d_query::model::Relation;
use core3d_query::resolver::{OrientationKind, ParserKind, SelectorKind};
use core3d_query::views::Verdict;
use core3d_query::{Resolver, ResolverConfig};
use std::sync::{Arc, Mutex};
use std::time::Duration;
use support::{Reply, StubServer};

fn chat(server: &StubServer, timeout_s: f64) -> ChatConfig {
    ChatConfig {
        base_url: server.base_url.clone(),
        model: "stub-model".into(),
        api_key_env: "CORE3D_TEST_KEY".into(),
        timeout_s,
        max_tokens: MaxTokens {
            parse: 40,
            index: 5,
            yes_no: 3,
        },
        seed: Some(7),
    }
}

/// Request `n` carried temperature 0, the seed and the token budget of its reply kind.
fn assert_budget(server: &StubServer, n: usize, max_tokens: u64) {
    let request = server.requests.lock().unwrap()[n].clone();
    assert_eq!(request["temperature"], 0, "{request}");
    assert_eq!(request["seed"], 7, "{request}");
    assert_eq!(request["max_tokens"], max_tokens, "{request}");
}

/// Two chairs and a table: the geometric answer to "the chair closest to the table" is 1.
fn room() -> ObjectMap {
    map_from_boxes(&[
        box_object(0, "table", [0.0, 0.0, 0.4], [1.0, 1.0, 0.8]),
        box_object(1, "chair", [1.0, 0.0, 0.5], [0.5, 0.5, 1.0]),
        box_object(2, "chair", [4.0, 0.0, 0.5], [0.5, 0.5, 1.0]),
    ])
}

const QUERY: &str = "the chair that is closest to the table";

fn llm_resolver(
    server: &StubServer,
    parser: ParserKind,
    selector: SelectorKind,
    timeout_s: f64,
) -> Resolver {
    Resolver::new(ResolverConfig {
        parser,
        selector,
        llm: chat(server, timeout_s),
        ..ResolverConfig::default()
    })
}

#[test]
fn the_llm_parser_reads_a_four_line_reply() {
    let server = StubServer::start(vec![Reply::Content(
        "chair, wooden\ntable\nclosest\n".into(),
    )]);
    let answer = llm_resolver(&server, ParserKind::Llm, SelectorKind::Geometric, 5.0)
        .resolve(&room(), QUERY)
        .unwrap();
    assert_eq!(answer.trace.parse.source, "llm");
    let parsed = answer.trace.parse.parsed.unwrap();
    assert_eq!(parsed.target.attributes, vec!["wooden"]);
    assert_eq!(answer.object.unwrap().id, 1);
    let prompt = server.prompt(0);
    assert!(prompt.starts_with("Your task is to strictly extract structured information"));
    assert!(prompt.contains(&format!("Text: {QUERY}")));
    assert_eq!(server.requests.lock().unwrap()[0]["model"], "stub-model");
    assert_budget(&server, 0, 40);
}

#[test]
fn a_null_seed_is_not_sent() {
    let server = StubServer::start(vec![Reply::Content("chair\ntable\nclosest\n".into())]);
    let mut config = chat(&server, 5.0);
    config.seed = None;
    let resolver = Resolver::new(ResolverConfig {
        parser: ParserKind::Llm,
        llm: config,
        ..ResolverConfig::default()
    });
    resolver.resolve(&room(), QUERY).unwrap();
    let request = server.requests.lock().unwrap()[0].clone();
    assert!(request.get("seed").is_none(), "{request}");
    assert_eq!(request["max_tokens"], 40);
}

#[test]
fn a_malformed_parse_reply_falls_back_with_a_warning() {
    let server = StubServer::start(vec![Reply::Content("The main object is a chair.".into())]);
    let answer = llm_resolver(&server, ParserKind::Llm, SelectorKind::Geometric, 5.0)
        .resolve(&room(), QUERY)
        .unwrap();
    assert_eq!(answer.trace.parse.source, "deterministic");
    assert!(
        answer.trace.parse.warnings[0].contains("expected 4 lines"),
        "{:?}",
        answer.trace.parse.warnings
    );
    assert_eq!(answer.object.unwrap().id, 1);
}

#[test]
fn http_errors_and_garbage_fall_back() {
    let server = StubServer::start(vec![
        Reply::Status(500, "{\"error\": \"overloaded\"}".into()),
        Reply::Garbage("<html>not json</html>".into()),
    ]);
    let resolver = llm_resolver(&server, ParserKind::Llm, SelectorKind::Geometric, 5.0);
    let first = resolver.resolve(&room(), QUERY).unwrap();
    assert!(
        first.trace.parse.warnings[0].contains("HTTP 500"),
        "{:?}",
        first.trace.parse.warnings
    );
    let second = resolver.resolve(&room(), QUERY).unwrap();
    assert!(
        second.trace.parse.warnings[0].contains("not a chat completion"),
        "{:?}",
        second.trace.parse.warnings
    );
    assert_eq!(second.object.unwrap().id, 1);
}

#[test]
fn a_timeout_falls_back() {
    let server = StubServer::start(vec![Reply::Delay(
        Duration::from_secs(3),
        "chair\ntable\nclosest\n".into(),
    )]);
    let started = std::time::Instant::now();
    let answer = llm_resolver(&server, ParserKind::Llm, SelectorKind::Geometric, 0.5)
        .resolve(&room(), QUERY)
        .unwrap();
    // hang bound: a good reply ends the wait at once, long before the 0.5 s timeout x retries.
    assert!(started.elapsed() < Duration::from_secs(3));
    assert_eq!(answer.trace.parse.source, "deterministic");
    assert!(
        answer.trace.parse.warnings[0].contains("cannot reach"),
        "{:?}",
        answer.trace.parse.warnings
    );
}

#[test]
fn the_llm_selector_picks_by_index_and_is_checked() {
    // The LLM says index 1, i.e. the second candidate (object 2), against the geometry.
    let server = StubServer::start(vec![
        Reply::Content("1".into()),
        Reply::Content("Index 7".into()),
    ]);
    let resolver = llm_resolver(&server, ParserKind::Deterministic, SelectorKind::Llm, 5.0);
    let answer = resolver.resolve(&room(), QUERY).unwrap();
    assert_eq!(answer.trace.choice.as_ref().unwrap().source, "llm");
    assert_eq!(answer.object.unwrap().id, 2);
    let prompt = server.prompt(0);
    assert!(prompt.contains("The main object is chair."));
    assert!(
        prompt.contains("Index 0: (x=1.00, y=0.00, z=0.50)"),
        "{prompt}"
    );
    assert!(
        prompt.contains("table[0]: (x=0.00, y=0.00, z=0.40)"),
        "{prompt}"
    );
    assert!(prompt
        .ends_with("Return only the numeric index (0, 1, 2, ...). Do not return anything else."));
    assert_budget(&server, 0, 5);
    let fallback = resolver.resolve(&room(), QUERY).unwrap();
    let choice = fallback.trace.choice.unwrap();
    assert_eq!(choice.source, "geometric");
    assert!(
        choice.warnings[0].contains("not a single index"),
        "{:?}",
        choice.warnings
    );
    assert_eq!(fallback.object.unwrap().id, 1);
}

/// A map with real points and one camera looking down +z at two candidate chairs, with its
/// colour image on disk.
fn viewed_room(dir: &std::path::Path) -> ObjectMap {
    let image_path = dir.join("frame0.png");
    image::RgbImage::from_pixel(64, 48, image::Rgb([90, 90, 90]))
        .save(&image_path)
        .unwrap();
    let camera = CameraView {
        frame_index: 0,
        width: 64,
        height: 48,
        intrinsics: Intrinsics {
            fx: 40.0,
            fy: 40.0,
            cx: 31.5,
            cy: 23.5,
        },
        camera_to_world: [
            1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0,
        ],
        source: image_path.display().to_string(),
    };
    let cloud = |x: f32| {
        let mut points = Vec::new();
        for i in 0..5 {
            for j in 0..5 {
                points.extend_from_slice(&[x + i as f32 * 0.05, j as f32 * 0.05, 3.0]);
            }
        }
        F32Array(points)
    };
    let mut map = room();
    map.cameras = vec![camera];
    for (object, x) in map.objects.iter_mut().zip([0.0f32, -1.0, 1.0]) {
        object.points = cloud(x);
    }
    map
}

#[test]
fn vlm_verification_drops_candidates_answered_no() {
    let dir = tempfile::tempdir().unwrap();
    let map = viewed_room(dir.path());
    let server = StubServer::start(vec![
        Reply::Content("No".into()),
        Reply::Content("Yes.".into()),
        Reply::Content("Yes".into()),
    ]);
    let resolver = Resolver::new(ResolverConfig {
        verify: true,
        vlm: chat(&server, 5.0),
        ..ResolverConfig::default()
    });
    let answer = resolver.resolve(&map, QUERY).unwrap();
    // Both chairs, then the table.
    assert_eq!(server.request_count(), 3);
    assert!(server.has_image(0) && server.has_image(1));
    assert_budget(&server, 0, 3);
    assert_budget(&server, 1, 3);
    assert!(server
        .prompt(0)
        .contains("Determine if the object chair is present inside the box"));
    let checks = &answer.trace.checks;
    assert_eq!(
        (checks[0].id, checks[0].kept, checks[0].frame),
        (1, false, Some(0))
    );
    assert_eq!((checks[1].id, checks[1].kept), (2, true));
    // Object 1 would win geometrically, but the VLM said it is no chair.
    assert_eq!(answer.object.unwrap().id, 2);
}

/// Four cameras around an anchor at the origin, at yaw 0, 90, 180 and 270 degrees, each 3 m
/// away and looking at it.
fn orbit(dir: &std::path::Path) -> ObjectMap {
    let mut cameras = Vec::new();
    for (index, yaw) in [0.0f64, 90.0, 180.0, 270.0].iter().enumerate() {
        let path = dir.join(format!("view{index}.png"));
        image::RgbImage::from_pixel(64, 48, image::Rgb([index as u8 * 40, 0, 0]))
            .save(&path)
            .unwrap();
        let (c, s) = (yaw.to_radians().cos(), yaw.to_radians().sin());
        cameras.push(CameraView {
            frame_index: index as u64,
            width: 64,
            height: 48,
            intrinsics: Intrinsics {
                fx: 40.0,
                fy: 40.0,
                cx: 31.5,
                cy: 23.5,
            },
            camera_to_world: core3d_api::look_at([3.0 * c, 3.0 * s, 0.5], [0.0, 0.0, 0.5]),
            source: path.display().to_string(),
        });
    }
    let mut points = Vec::new();
    for i in -2..=2 {
        for j in -2..=2 {
            for k in 0..5 {
                points.extend_from_slice(&[i as f32 * 0.1, j as f32 * 0.1, 0.3 + k as f32 * 0.1]);
            }
        }
    }
    let bed = MapObject {
        id: 0,
        points: F32Array(points),
        colors: Vec::new(),
        voxels: Default::default(),
        embedding: None,
        label: Some("bed".into()),
        score: None,
        top_labels: Vec::new(),
        bbox_min: [-0.2, -0.2, 0.3],
        bbox_max: [0.2, 0.2, 0.7],
        centroid: [0.0, 0.0, 0.5],
        views: Vec::new(),
    };
    let mut map = map_from_boxes(&[
        box_object(1, "chair", [0.0, 2.0, 0.5], [0.4, 0.4, 1.0]),
        box_object(2, "chair", [0.0, -2.0, 0.5], [0.4, 0.4, 1.0]),
    ]);
    map.objects.insert(0, bed);
    map.cameras = cameras;
    map
}

fn vlm_orientation(server: &StubServer) -> Resolver {
    Resolver::new(ResolverConfig {
        orientation: OrientationKind::Vlm,
        vlm: chat(server, 5.0),
        ..ResolverConfig::default()
    })
}

const BEHIND_THE_BED: &str = "facing the front of the bed, choose the chair that is behind it";

#[test]
fn vlm_orientation_chooses_a_view_from_the_grid() {
    let dir = tempfile::tempdir().unwrap();
    let map = orbit(dir.path());
    // The views are tiled in yaw order 0, 90, 180, 270; the VLM says the front is view 1:
    // the bed's front faces +y (yaw 90).
    let server = StubServer::start(vec![Reply::Content("1".into())]);
    let resolver = vlm_orientation(&server);
    let answer = resolver.resolve(&map, BEHIND_THE_BED).unwrap();
    let orientation = answer.trace.orientation.clone().unwrap();
    assert_eq!(orientation.source, "vlm");
    assert_eq!(orientation.yaw_deg, 90.0);
    assert!(server.has_image(0));
    assert!(server.prompt(0).contains("from the 'front' view"));
    assert_budget(&server, 0, 5);
    // Behind a bed facing +y is -y: chair 2.
    assert_eq!(answer.object.unwrap().id, 2);
}

#[test]
fn a_bad_orientation_reply_keeps_the_geometric_default() {
    let dir = tempfile::tempdir().unwrap();
    let map = orbit(dir.path());
    let server = StubServer::start(vec![Reply::Content("the second one".into())]);
    let resolver = vlm_orientation(&server);
    let answer = resolver.resolve(&map, BEHIND_THE_BED).unwrap();
    let orientation = answer.trace.orientation.unwrap();
    assert!(
        orientation
            .source
            .starts_with("geometric (VLM orientation failed"),
        "{}",
        orientation.source
    );
}

// Issue 19, section 2: retrieval as the paper describes it.

#[test]
fn a_blank_related_line_is_a_query_for_the_target_alone() {
    // The prompt's line 2 may be left blank ("Leave blank if none").
    let server = StubServer::start(vec![Reply::Content("chair, wooden\n\nclosest\n".into())]);
    // The far chair is the bigger one: with no related object the biggest candidate wins, not
    // the one the table would make closest.
    let map = map_from_boxes(&[
        box_object(0, "table", [0.0, 0.0, 0.4], [1.0, 1.0, 0.8]),
        box_object(1, "chair", [1.0, 0.0, 0.5], [0.5, 0.5, 1.0]),
        box_object(2, "chair", [4.0, 0.0, 0.5], [0.7, 0.6, 1.0]),
    ]);
    let answer = llm_resolver(&server, ParserKind::Llm, SelectorKind::Geometric, 5.0)
        .resolve(&map, "the wooden chair")
        .unwrap();
    assert_eq!(answer.trace.parse.source, "llm");
    assert!(
        answer.trace.parse.warnings.is_empty(),
        "{:?}",
        answer.trace.parse.warnings
    );
    let parsed = answer.trace.parse.parsed.unwrap();
    assert!(parsed.anchors.is_empty());
    assert_eq!(parsed.relation, Relation::None);
    assert_eq!(parsed.target.attributes, vec!["wooden"]);
    assert_eq!(answer.object.unwrap().id, 2);
}

/// A map whose objects stand before one camera looking down +z: each `(object, x)` gets a
/// 5 x 5 grid of points at `x` and depth 3 m, or, for `None`, behind the camera (no view).
fn viewed(dir: &std::path::Path, objects: &[(SceneObject, Option<f32>)]) -> ObjectMap {
    let mut map = viewed_room(dir);
    let boxes: Vec<SceneObject> = objects.iter().map(|(o, _)| o.clone()).collect();
    let cameras = std::mem::take(&mut map.cameras);
    map = map_from_boxes(&boxes);
    map.cameras = cameras;
    for (object, (_, x)) in map.objects.iter_mut().zip(objects) {
        let (x, depth) = x.map_or((0.0, -3.0), |x| (x, 3.0));
        let mut points = Vec::new();
        for i in 0..5 {
            for j in 0..5 {
                points.extend_from_slice(&[x + i as f32 * 0.05, j as f32 * 0.05, depth]);
            }
        }
        object.points = F32Array(points);
    }
    map
}

fn verifying(server: &StubServer) -> Resolver {
    Resolver::new(ResolverConfig {
        verify: true,
        vlm: chat(server, 5.0),
        ..ResolverConfig::default()
    })
}

fn kept(answer: &core3d_query::Answer) -> Vec<(u32, &str, Verdict, bool)> {
    answer
        .trace
        .checks
        .iter()
        .map(|c| (c.id, c.name.as_str(), c.verdict, c.kept))
        .collect()
}

#[test]
fn vlm_verification_checks_the_related_objects_too() {
    let dir = tempfile::tempdir().unwrap();
    // Chair 1 is 1 m from table 0, chair 2 is 2 m from table 3.
    let map = viewed(
        dir.path(),
        &[
            (
                box_object(0, "table", [0.0, 0.0, 0.4], [1.0, 1.0, 0.8]),
                Some(-2.0),
            ),
            (
                box_object(1, "chair", [1.0, 0.0, 0.5], [0.5, 0.5, 1.0]),
                Some(-1.0),
            ),
            (
                box_object(2, "chair", [4.0, 0.0, 0.5], [0.5, 0.5, 1.0]),
                Some(1.0),
            ),
            (
                box_object(3, "table", [6.0, 0.0, 0.4], [1.0, 1.0, 0.8]),
                Some(2.0),
            ),
        ],
    );
    let server = StubServer::start(vec![
        Reply::Content("Yes".into()),
        Reply::Content("Yes".into()),
        Reply::Content("No".into()),
        Reply::Content("Yes".into()),
    ]);
    let answer = verifying(&server).resolve(&map, QUERY).unwrap();
    assert_eq!(server.request_count(), 4);
    assert!(server
        .prompt(2)
        .contains("Determine if the object table is present inside the box"));
    assert_eq!(
        kept(&answer),
        vec![
            (1, "chair", Verdict::Yes, true),
            (2, "chair", Verdict::Yes, true),
            (0, "table", Verdict::No, false),
            (3, "table", Verdict::Yes, true),
        ]
    );
    let tables = &answer.trace.candidates[1];
    assert_eq!(tables.name, "table");
    assert_eq!(
        tables.candidates[0].dropped.as_deref(),
        Some("VLM answered `No`")
    );
    // Table 0 is no table, so the chair closest to a table is chair 2.
    assert_eq!(answer.object.unwrap().id, 2);
}

#[test]
fn an_unclear_reply_stays_only_when_no_candidate_of_its_name_passes() {
    let dir = tempfile::tempdir().unwrap();
    let map = viewed_room(dir.path());
    let server = StubServer::start(vec![
        Reply::Content("Possibly".into()),
        Reply::Content("Yes".into()),
        Reply::Content("It is hard to say".into()),
    ]);
    let answer = verifying(&server).resolve(&map, QUERY).unwrap();
    assert_eq!(
        kept(&answer),
        vec![
            (1, "chair", Verdict::Unclear, false),
            (2, "chair", Verdict::Yes, true),
            (0, "table", Verdict::Unclear, true),
        ]
    );
    assert_eq!(answer.trace.checks[0].answer, "Possibly");
    let chairs = &answer.trace.candidates[0];
    assert_eq!(
        chairs.candidates[0].dropped.as_deref(),
        Some("unverified (Possibly) while another `chair` passed the VLM check")
    );
    let choice = answer.trace.choice.as_ref().unwrap();
    assert!(
        choice
            .warnings
            .contains(&"no candidate of `table` passed the VLM check; 1 unverified kept".into()),
        "{:?}",
        choice.warnings
    );
    // Chair 1 would win geometrically, but only chair 2 passed.
    assert_eq!(answer.object.unwrap().id, 2);
}

#[test]
fn a_candidate_no_view_shows_follows_the_same_rule() {
    let dir = tempfile::tempdir().unwrap();
    let map = viewed(
        dir.path(),
        &[
            (
                box_object(0, "table", [0.0, 0.0, 0.4], [1.0, 1.0, 0.8]),
                None,
            ),
            (
                box_object(1, "chair", [1.0, 0.0, 0.5], [0.5, 0.5, 1.0]),
                None,
            ),
            (
                box_object(2, "chair", [4.0, 0.0, 0.5], [0.5, 0.5, 1.0]),
                Some(1.0),
            ),
        ],
    );
    let server = StubServer::start(vec![Reply::Content("Yes".into())]);
    let answer = verifying(&server).resolve(&map, QUERY).unwrap();
    // Only chair 2 is in view: one request.
    assert_eq!(server.request_count(), 1);
    assert_eq!(
        kept(&answer),
        vec![
            (1, "chair", Verdict::NoView, false),
            (2, "chair", Verdict::Yes, true),
            (0, "table", Verdict::NoView, true),
        ]
    );
    assert_eq!(answer.trace.checks[0].frame, None);
    assert_eq!(answer.object.unwrap().id, 2);
}

/// Four cameras around `center`, at yaw 0, 90, 180 and 270 degrees, 3 m away, looking at it
/// through a narrow lens (18 degrees across), so that they see nothing far off their axis.
fn narrow_orbit(dir: &std::path::Path, center: [f64; 2], first_frame: u64) -> Vec<CameraView> {
    let mut cameras = Vec::new();
    for (index, yaw) in [0.0f64, 90.0, 180.0, 270.0].iter().enumerate() {
        let frame_index = first_frame + index as u64;
        let path = dir.join(format!("view{frame_index}.png"));
        image::RgbImage::from_pixel(64, 48, image::Rgb([index as u8 * 40, 0, 0]))
            .save(&path)
            .unwrap();
        let (c, s) = (yaw.to_radians().cos(), yaw.to_radians().sin());
        cameras.push(CameraView {
            frame_index,
            width: 64,
            height: 48,
            intrinsics: Intrinsics {
                fx: 200.0,
                fy: 200.0,
                cx: 31.5,
                cy: 23.5,
            },
            camera_to_world: core3d_api::look_at(
                [center[0] + 3.0 * c, center[1] + 3.0 * s, 0.5],
                [center[0], center[1], 0.5],
            ),
            source: path.display().to_string(),
        });
    }
    cameras
}

/// A bed of points 0.4 m across standing at `center`.
fn bed_at(id: u32, center: [f32; 2]) -> MapObject {
    let mut points = Vec::new();
    for i in -2..=2 {
        for j in -2..=2 {
            for k in 0..5 {
                points.extend_from_slice(&[
                    center[0] + i as f32 * 0.1,
                    center[1] + j as f32 * 0.1,
                    0.3 + k as f32 * 0.1,
                ]);
            }
        }
    }
    MapObject {
        id,
        points: F32Array(points),
        colors: Vec::new(),
        voxels: Default::default(),
        embedding: None,
        label: Some("bed".into()),
        score: None,
        top_labels: Vec::new(),
        bbox_min: [center[0] - 0.2, center[1] - 0.2, 0.3],
        bbox_max: [center[0] + 0.2, center[1] + 0.2, 0.7],
        centroid: [center[0], center[1], 0.5],
        views: Vec::new(),
    }
}

/// Two beds, each with its own four views (images under `dir`). Chair 2 is 3 m south of bed
/// 0, chair 3 is 1.2 m north of bed 1.
fn two_beds(dir: &std::path::Path) -> ObjectMap {
    let mut map = map_from_boxes(&[
        box_object(2, "chair", [0.0, -3.0, 0.5], [0.4, 0.4, 1.0]),
        box_object(3, "chair", [10.0, 11.2, 0.5], [0.4, 0.4, 1.0]),
    ]);
    map.objects.insert(0, bed_at(0, [0.0, 0.0]));
    map.objects.insert(1, bed_at(1, [10.0, 10.0]));
    map.cameras = narrow_orbit(dir, [0.0, 0.0], 0);
    map.cameras.extend(narrow_orbit(dir, [10.0, 10.0], 4));
    map
}

#[test]
fn vlm_orientation_grounds_every_anchor_candidate() {
    let dir = tempfile::tempdir().unwrap();
    let map = two_beds(dir.path());
    // Bed 0's front is its view 1 (it faces +y), bed 1's its view 3 (it faces -y).
    let server = StubServer::start(vec![Reply::Content("1".into()), Reply::Content("3".into())]);
    let answer = vlm_orientation(&server)
        .resolve(&map, BEHIND_THE_BED)
        .unwrap();
    assert_eq!(server.request_count(), 2);
    assert!(server.has_image(0) && server.has_image(1));
    let fronts: Vec<(u32, f32, &str)> = answer
        .trace
        .orientations
        .iter()
        .map(|o| (o.anchor, o.yaw_deg, o.source.as_str()))
        .collect();
    assert_eq!(fronts, vec![(0, 90.0, "vlm"), (1, -90.0, "vlm")]);
    // Behind bed 1 (facing -y) is +y: chair 3, 1.2 m out, beats chair 2 behind bed 0 (3 m).
    // With bed 0's front for both, chair 3 would be in front of bed 1 and chair 2 win.
    assert_eq!(answer.object.unwrap().id, 3);
    assert_eq!(answer.trace.orientation.unwrap().anchor, 1);
}

#[test]
fn an_orientation_on_line_4_is_grounded_whatever_line_3_says() {
    // The paper grounds orientation "if Omega specifies" one; line 3 (here `closest`) is not
    // view-dependent, line 4 names the bed's front.
    let dir = tempfile::tempdir().unwrap();
    let map = two_beds(dir.path());
    let llm = StubServer::start(vec![Reply::Content(
        "chair\nbed\nclosest\nbed: front\n".into(),
    )]);
    let vlm = StubServer::start(vec![Reply::Content("1".into()), Reply::Content("3".into())]);
    let resolver = Resolver::new(ResolverConfig {
        parser: ParserKind::Llm,
        orientation: OrientationKind::Vlm,
        llm: chat(&llm, 5.0),
        vlm: chat(&vlm, 5.0),
        ..ResolverConfig::default()
    });
    let answer = resolver
        .resolve(&map, "facing the bed, the chair closest to it")
        .unwrap();
    assert_eq!(answer.trace.parse.source, "llm");
    assert_eq!(vlm.request_count(), 2);
    let grounded: Vec<(u32, &str)> = answer
        .trace
        .orientations
        .iter()
        .map(|o| (o.anchor, o.source.as_str()))
        .collect();
    assert_eq!(grounded, vec![(0, "vlm"), (1, "vlm")]);
}

#[test]
fn the_llm_selection_prompt_lists_every_grounded_front() {
    let dir = tempfile::tempdir().unwrap();
    let map = two_beds(dir.path());
    let vlm = StubServer::start(vec![Reply::Content("1".into()), Reply::Content("3".into())]);
    let llm = StubServer::start(vec![Reply::Content("0".into())]);
    let resolver = Resolver::new(ResolverConfig {
        orientation: OrientationKind::Vlm,
        selector: SelectorKind::Llm,
        vlm: chat(&vlm, 5.0),
        llm: chat(&llm, 5.0),
        ..ResolverConfig::default()
    });
    let answer = resolver.resolve(&map, BEHIND_THE_BED).unwrap();
    let prompt = llm.prompt(0);
    assert!(prompt.contains("bed[0] (front): [90]"), "{prompt}");
    assert!(prompt.contains("bed[1] (front): [-90]"), "{prompt}");
    assert!(prompt.contains("Forward = -90° (-y)"), "{prompt}");
    assert_eq!(answer.trace.choice.unwrap().source, "llm");
    // Index 0 of the candidates (chair 2), placed against bed 0.
    assert_eq!(answer.object.unwrap().id, 2);
    assert_eq!(answer.trace.orientation.unwrap().anchor, 0);
}

#[test]
fn parsing_and_selection_can_use_two_endpoints() {
    let parse_server = StubServer::start(vec![Reply::Content("chair\ntable\nclosest\n".into())]);
    let select_server = StubServer::start(vec![Reply::Content("1".into())]);
    let mut parse_chat = chat(&parse_server, 5.0);
    parse_chat.model = "gpt-5-mini".into();
    let mut select_chat = chat(&select_server, 5.0);
    select_chat.model = "o4-mini".into();
    let config = ResolverConfig {
        parser: ParserKind::Llm,
        selector: SelectorKind::Llm,
        parse_llm: Some(parse_chat),
        select_llm: Some(select_chat),
        ..ResolverConfig::default()
    };
    assert!(config.problems().is_empty(), "{:?}", config.problems());
    let answer = Resolver::new(config).resolve(&room(), QUERY).unwrap();
    assert_eq!(answer.trace.parse.source, "llm");
    assert_eq!(answer.trace.choice.as_ref().unwrap().source, "llm");
    assert_eq!(
        (parse_server.request_count(), select_server.request_count()),
        (1, 1)
    );
    assert!(parse_server
        .prompt(0)
        .starts_with("Your task is to strictly extract structured information"));
    assert_eq!(
        parse_server.requests.lock().unwrap()[0]["model"],
        "gpt-5-mini"
    );
    assert!(select_server
        .prompt(0)
        .contains("The main object is chair."));
    assert_eq!(
        select_server.requests.lock().unwrap()[0]["model"],
        "o4-mini"
    );
    assert_eq!(answer.object.unwrap().id, 2);
}

#[test]
fn one_llm_serves_both_stages_by_default() {
    let server = StubServer::start(vec![
        Reply::Content("chair\ntable\nclosest\n".into()),
        Reply::Content("1".into()),
    ]);
    let answer = llm_resolver(&server, ParserKind::Llm, SelectorKind::Llm, 5.0)
        .resolve(&room(), QUERY)
        .unwrap();
    assert_eq!(server.request_count(), 2);
    assert!(server.prompt(0).starts_with("Your task"));
    assert!(server.prompt(1).contains("The main object is chair."));
    assert_eq!(answer.object.unwrap().id, 2);
}

/// Embeds on three axes, "black", "chair" and "table", and records what it was asked.
struct Axes(Arc<Mutex<Vec<String>>>);

impl TextEmbedder for Axes {
    fn embed(&self, text: &str) -> Result<Vec<f32>, String> {
        self.0
            .lock()
            .map_err(|e| e.to_string())?
            .push(text.to_string());
        let axis = |word: &str| if text.contains(word) { 1.0 } else { 0.0 };
        Ok(vec![axis("black"), axis("chair"), axis("table")])
    }
}

#[test]
fn mining_embeds_the_parsed_attributes() {
    let server = StubServer::start(vec![Reply::Content(
        "chair, black\ntable\nclosest\n".into(),
    )]);
    let mut map = room();
    // Chair 1 is a plain chair, chair 2 a black one.
    for (object, embedding) in
        map.objects
            .iter_mut()
            .zip([[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [1.0, 1.0, 0.0]])
    {
        object.embedding = Some(F32Array(embedding.to_vec()));
    }
    let asked = Arc::new(Mutex::new(Vec::new()));
    let resolver = Resolver::new(ResolverConfig {
        parser: ParserKind::Llm,
        top_k: 1,
        llm: chat(&server, 5.0),
        ..ResolverConfig::default()
    })
    .with_embedder(Box::new(Axes(asked.clone())));
    let answer = resolver
        .resolve(&map, "the black chair that is closest to the table")
        .unwrap();
    assert_eq!(answer.trace.parse.source, "llm");
    assert_eq!(
        *asked.lock().unwrap(),
        vec!["a photo of a black chair", "a photo of a table"]
    );
    let mined = &answer.trace.candidates[0];
    assert_eq!(
        (mined.name.as_str(), mined.text.as_str()),
        ("chair", "a photo of a black chair")
    );
    // "a photo of a chair" would have ranked the plain chair first.
    assert_eq!(answer.object.unwrap().id, 2);
}

#[test]
fn a_duplicate_of_any_larger_neighbour_is_dropped() {
    let server = StubServer::start(vec![Reply::Content("chair\ntable\nclosest\n".into())]);
    let voxels =
        |range: std::ops::Range<i32>| I32Array(range.flat_map(|x| [x, 0, 0]).collect::<Vec<i32>>());
    // Chair 3 is closest to the table, then chair 2, then chair 1. Chair 1 has 10 voxels,
    // chair 2 shares 6 of its 8 with it (0.75), chair 3 shares 1 of its 4 with chair 1 (0.25)
    // and 3 with chair 2 (0.75): both are duplicates, though chair 2 is dropped itself.
    let mut map = map_from_boxes(&[
        box_object(0, "table", [0.0, 0.0, 0.4], [1.0, 1.0, 0.8]),
        box_object(1, "chair", [3.0, 0.0, 0.5], [0.5, 0.5, 1.0]),
        box_object(2, "chair", [2.0, 0.0, 0.5], [0.5, 0.5, 1.0]),
        box_object(3, "chair", [1.0, 0.0, 0.5], [0.5, 0.5, 1.0]),
    ]);
    for (object, range) in map.objects.iter_mut().zip([100..105, 0..10, 4..12, 9..13]) {
        object.voxels = voxels(range);
    }
    let answer = llm_resolver(&server, ParserKind::Llm, SelectorKind::Geometric, 5.0)
        .resolve(&map, QUERY)
        .unwrap();
    assert_eq!(answer.trace.parse.source, "llm");
    let dropped: Vec<(u32, Option<&str>)> = answer.trace.candidates[0]
        .candidates
        .iter()
        .map(|c| (c.id, c.dropped.as_deref()))
        .collect();
    assert_eq!(
        dropped,
        vec![
            (1, None),
            (2, Some("duplicate of larger object 1")),
            (3, Some("duplicate of larger object 2")),
        ]
    );
    assert_eq!(answer.object.unwrap().id, 1);
}
