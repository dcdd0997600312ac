//! The LLM and VLM paths of the resolver against a real HTTP stub on 127.0.0.1: good replies,
//! malformed ones, HTTP errors and timeouts.

mod support;

use core3d_api::{CameraView, F32Array, Intrinsics, MapObject, ObjectMap};
use core3d_query::chat::{ChatConfig, MaxTokens};
use core3d_query::map_view::{box_object, map_from_boxes};
use core3d_query::resolver::{OrientationKind, ParserKind, SelectorKind};
use core3d_query::{Resolver, ResolverConfig};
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
    ]);
    let resolver = Resolver::new(ResolverConfig {
        verify: true,
        vlm: chat(&server, 5.0),
        ..ResolverConfig::default()
    });
    let answer = resolver.resolve(&map, QUERY).unwrap();
    assert_eq!(server.request_count(), 2);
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
