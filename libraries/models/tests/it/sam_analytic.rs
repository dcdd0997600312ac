//! The SAM mask generators on ONNX Runtime with the analytic test models of
//! `tests/models/sam-analytic*` (`tools/make_sam_analytic.py`), whose masks are known in closed
//! form: the exact masks after thresholds, NMS and the tau_k filter, worked out by hand.
//! Needs the onnxruntime library from `scripts/setup`.

use core3d_api::{
    AnyMessage, BuildContext, Disconnected, F32Array, Frame, Input, Intrinsics, Mask, MaskSet,
    NodeInstance, OperatorDescriptor, OutputSink, Outputs,
};
use core3d_models::sam::{open_granularity, open_sam, LevelsFrom, SamParams, SemanticSamParams};
use core3d_models::SessionParams;
use core3d_operators::mask_generator::automatic::{ProgressiveSettings, SamAmgSettings};
use std::path::PathBuf;
use std::sync::Arc;

fn models() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../tests/models")
}

fn folder(name: &str) -> String {
    models().join(name).display().to_string()
}

/// Square of half-width `half` on (x, y) clipped to 32 x 32: `[x0, y0, x1, y1, level]`.
fn square(x: i32, y: i32, half: i32, level: u32) -> [u32; 5] {
    let clip = |v: i32| v.clamp(0, 32) as u32;
    [
        clip(x - half),
        clip(y - half),
        clip(x + half + 1),
        clip(y + half + 1),
        level,
    ]
}

fn boxes(masks: &[Mask]) -> Vec<[u32; 5]> {
    masks
        .iter()
        .map(|m| {
            assert_eq!(
                m.area,
                m.bbox.width() * m.bbox.height(),
                "analytic masks are full squares"
            );
            [m.bbox.x0, m.bbox.y0, m.bbox.x1, m.bbox.y1, m.level as u32]
        })
        .collect()
}

fn grey_frame(width: u32, height: u32) -> Frame {
    let pixels = (width * height) as usize;
    Frame {
        index: 0,
        timestamp_s: 0.0,
        width,
        height,
        rgb: (0..pixels * 3).map(|i| (i % 251) as u8).collect(),
        depth_m: F32Array(vec![1.0; pixels]),
        camera_to_world: [
            1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0,
        ],
        intrinsics: Intrinsics {
            fx: 30.0,
            fy: 30.0,
            cx: 16.0,
            cy: 16.0,
        },
        source: "test".into(),
    }
}

#[test]
fn sam_masks_are_the_hand_computed_set() {
    let params = SamParams {
        session: SessionParams {
            model: folder("sam-analytic"),
            ..SamParams::default().session
        },
        generator: SamAmgSettings {
            points_per_side: 4,
            points_per_batch: 6,
            ..SamAmgSettings::default()
        },
    };
    let mut pair = open_sam(&params).expect("open the analytic SAM pair");
    let frame = grey_frame(32, 32);
    let mut decoder = pair.encode(&frame.rgb, 32, 32).expect("encode");
    let (masks, counts) = params
        .generator
        .generate(&mut decoder, 32, 32)
        .expect("masks");
    assert_eq!((counts.calls, counts.prompts), (3, 16));
    // Grid points 4, 12, 20, 28; row 28 unstable. 9x9 at x = 4 (IoU 0.965), twelve 5x5 (0.95),
    // the 17x17 of cells (8, 8) and (8, 24) once each (0.945, duplicates removed by NMS),
    // 9x9 at x = 12 (0.915); the x = 12 17x17 copies (0.895) are NMS duplicates.
    let mut expected = Vec::new();
    expected.extend([4, 12, 20].map(|y| square(4, y, 4, 0)));
    for y in [4, 12, 20] {
        expected.extend([4, 12, 20, 28].map(|x| square(x, y, 2, 0)));
    }
    expected.extend([square(8, 8, 8, 0), square(8, 24, 8, 0)]);
    expected.extend([4, 12, 20].map(|y| square(12, y, 4, 0)));
    assert_eq!(boxes(&masks), expected);
    let scores: Vec<f32> = masks.iter().map(|m| m.score).collect();
    for (score, want) in scores.iter().zip(
        [0.965f32; 3]
            .into_iter()
            .chain([0.95; 12])
            .chain([0.945; 2])
            .chain([0.915; 3]),
    ) {
        assert!((score - want).abs() < 1e-5, "{scores:?}");
    }
}

/// The progressive masks of the grey 32 x 32 frame on a 4 x 4 grid.
fn progressive_masks(model: &str, generator: ProgressiveSettings) -> Vec<[u32; 5]> {
    let levels_from = if model == "sam-analytic" {
        LevelsFrom::SamMultimask
    } else {
        LevelsFrom::SemanticSam
    };
    let params = SemanticSamParams {
        session: SessionParams {
            model: folder(model),
            ..SemanticSamParams::default().session
        },
        levels_from,
        generator: ProgressiveSettings {
            points_per_side: 4,
            ..generator
        },
    };
    let mut pair = open_granularity(&params).expect("open the analytic pair");
    let levels = pair.level_channels().to_vec();
    let frame = grey_frame(32, 32);
    let (masks, _) = pair
        .with_frame(&frame.rgb, 32, 32, |decoder| {
            params.generator.generate(decoder, &levels, 32, 32)
        })
        .expect("masks");
    boxes(&masks)
}

fn progressive(model: &str, certainty: f32, taus: [f64; 3]) -> Vec<[u32; 5]> {
    progressive_masks(
        model,
        ProgressiveSettings {
            levels: vec![1, 2, 3],
            certainty_threshold: certainty,
            overlap_thresholds: taus.to_vec(),
            ..ProgressiveSettings::default()
        },
    )
}

#[test]
fn progressive_masks_with_three_levels_are_the_hand_computed_set() {
    // Level 1 (17x17): A = cell (8, 8), B = cell (8, 24). Level 2 (9x9 at x = 4, 12): each
    // inside A or B, overlap 1 >= tau_2 = 0.5: suppressed. Level 3 (5x5): inside A or B at
    // x = 4, 12 (suppressed at tau_3 = 0.8); at x = 20, 28 they overlap nothing: added.
    let (a, b) = (square(8, 8, 8, 1), square(8, 24, 8, 1));
    let mut fine_added = vec![a, b];
    for y in [4, 12, 20] {
        fine_added.extend([20, 28].map(|x| square(x, y, 2, 3)));
    }
    // The same through both level sources: (a) Semantic-SAM's contract (levels 1..3 of six,
    // stored in Semantic-SAM's query order) and (b) SAM's three multimask outputs taken as
    // three levels (levels_from: sam_multimask).
    for model in ["semantic-sam-analytic", "sam-analytic"] {
        assert_eq!(
            progressive(model, 0.88, [1.0, 0.5, 0.8]),
            fine_added,
            "{model}"
        );
        // tau_cer 0.86 admits the 9x9 squares at x = 20 (IoU 0.865): 9 of their 81 pixels lie
        // in A or B (1/9 = 0.111): kept at tau_2 = 0.2, where they then cover the 5x5 ones at
        // x = 20; suppressed at tau_2 = 0.1.
        let mut parts_added = vec![a, b];
        parts_added.extend([4, 12, 20].map(|y| square(20, y, 4, 2)));
        parts_added.extend([4, 12, 20].map(|y| square(28, y, 2, 3)));
        assert_eq!(
            progressive(model, 0.86, [1.0, 0.2, 0.8]),
            parts_added,
            "{model}"
        );
        assert_eq!(
            progressive(model, 0.86, [1.0, 0.1, 0.8]),
            fine_added,
            "{model}"
        );
    }
}

#[test]
fn six_levels_by_hand_on_the_semantic_sam_contract() {
    // The defaults: six levels, tau = [0.3, 0.3, 0.4, 0.5, 0.6, 0.7], tau_cer 0.88. Stable
    // rows y = 4, 12, 20 (row 28 fails stability). Levels 1..3 as above: A, B, then the 5x5
    // at x = 20, 28. Level 4 (3x3 on the point): at x = 4, 12 inside A or B (1 >= 0.5);
    // at x = 20, 28 inside the level-3 5x5 squares: dropped. Level 5 (1x1 on the point):
    // inside those too. Level 6 (1x1 two pixels right of and below the point, on the
    // 4-lattice): at x = 4, 12 inside A or B; at x + 2 = 22 and 30 inside the 5x5 squares
    // (columns 18..=22 and 26..=30, rows y - 2..=y + 2): all covered.
    let six = progressive_masks("semantic-sam-analytic", ProgressiveSettings::default());
    let mut expected = vec![square(8, 8, 8, 1), square(8, 24, 8, 1)];
    for y in [4, 12, 20] {
        expected.extend([20, 28].map(|x| square(x, y, 2, 3)));
    }
    assert_eq!(six, expected);
    // One level alone (the ablation rows): level 4 is twelve 3x3 squares, level 6 twelve
    // single pixels at (x + 2, y + 2).
    let single = |level: u8| {
        progressive_masks(
            "semantic-sam-analytic",
            ProgressiveSettings {
                levels: vec![level],
                overlap_thresholds: vec![1.0],
                ..ProgressiveSettings::default()
            },
        )
    };
    let mut three = Vec::new();
    let mut dots = Vec::new();
    for y in [4, 12, 20] {
        three.extend([4, 12, 20, 28].map(|x| square(x, y, 1, 4)));
        dots.extend([4, 12, 20, 28].map(|x| square(x + 2, y + 2, 0, 6)));
    }
    assert_eq!(single(4), three);
    assert_eq!(single(6), dots);
    // Level 2 alone: the 9x9 squares that pass tau_cer (x = 4, 12), higher IoU first.
    let mut parts = Vec::new();
    for x in [4, 12] {
        parts.extend([4, 12, 20].map(|y| square(x, y, 4, 2)));
    }
    assert_eq!(single(2), parts);
}

struct Collect(Vec<AnyMessage>);

impl OutputSink for Collect {
    fn send(&mut self, _port: usize, _seq: u64, data: AnyMessage) -> Result<(), Disconnected> {
        self.0.push(data);
        Ok(())
    }
}

fn descriptor(kind: &str) -> OperatorDescriptor {
    core3d_models::descriptors()
        .into_iter()
        .find(|d| d.kind == kind)
        .expect("registered kind")
}

fn run_node(kind: &str, params: serde_json::Value, frame: Frame) -> Result<MaskSet, String> {
    let descriptor = descriptor(kind);
    let params = params.as_object().cloned().unwrap_or_default();
    let context = BuildContext::new("masks", std::env::temp_dir(), 0, 1);
    let instance = descriptor
        .build(&params, &context)
        .map_err(|e| e.to_string())?;
    let NodeInstance::Operator(mut operator) = instance else {
        return Err("not an operator".into());
    };
    let mut sink = Collect(Vec::new());
    let mut outputs = Outputs::new(&descriptor.outputs, &mut sink);
    let input = Input {
        port: "frames",
        seq: 0,
        data: Arc::new(frame),
    };
    operator
        .process(&input, &mut outputs)
        .map_err(|e| e.to_string())?;
    let message = sink.0.pop().ok_or("no output")?;
    let set = message.downcast::<MaskSet>().map_err(|_| "not a MaskSet")?;
    Ok((*set).clone())
}

#[test]
fn the_nodes_run_on_a_non_square_frame() {
    // 48 x 24 (L = 48): cells of 12 / 24 px, squares of half-width 3.75 / 6.75 / 12.75 px.
    let set = run_node(
        "mask_generator/semantic_sam",
        serde_json::json!({"model": folder("semantic-sam-analytic"), "points_per_side": 4}),
        grey_frame(48, 24),
    )
    .expect("run");
    assert!(!set.masks.is_empty());
    for mask in &set.masks {
        mask.check(48, 24).expect("mask fits the frame");
    }
    let set = run_node(
        "mask_generator/sam",
        serde_json::json!({"model": folder("sam-analytic"), "points_per_side": 4}),
        grey_frame(48, 24),
    )
    .expect("run");
    // Points x = 6, 18, 30, 42 and y = 3, 9, 15, 21 (row 21 >= 0.75 * 24 is unstable). The
    // finest output is a 7x7 square (|d| <= 3) on the point snapped to the 12-pixel lattice:
    // x stays, y = 3 and 9 both snap to 6 (NMS keeps the first), y = 15 to 18.
    let small: Vec<_> = set
        .masks
        .iter()
        .filter(|m| m.area == 49)
        .map(|m| (m.bbox.x0, m.bbox.y0))
        .collect();
    let mut expected: Vec<(u32, u32)> = [3, 15, 27, 39].map(|x| (x, 3)).to_vec();
    expected.extend([3, 15, 27, 39].map(|x| (x, 15)));
    assert_eq!(small, expected);
}

#[test]
fn bad_models_are_clear_errors() {
    let error = |kind: &str, params: serde_json::Value| {
        run_node(kind, params, grey_frame(32, 32)).expect_err("must fail")
    };
    // Wrong manifest task: a CLIP folder given to the SAM node.
    let message = error(
        "mask_generator/sam",
        serde_json::json!({"model": folder("clip-tiny")}),
    );
    assert!(
        message.contains("no `sam_encoder` network") && message.contains("model.yaml"),
        "{message}"
    );
    // A level the decoder does not have: SAM's stand-in has levels 1..3 only.
    let message = error(
        "mask_generator/semantic_sam",
        serde_json::json!({"model": folder("sam-analytic"), "levels_from": "sam_multimask", "levels": [1, 4], "overlap_thresholds": [0.5, 0.5]}),
    );
    assert!(
        message.contains("granularity level 4") && message.contains("levels 1..3"),
        "{message}"
    );
    // A SAM folder where Semantic-SAM is asked for: never silently SAM's three outputs.
    let message = error(
        "mask_generator/semantic_sam",
        serde_json::json!({"model": folder("sam-analytic")}),
    );
    assert!(
        message.contains("semantic_sam_encoder") && message.contains("levels_from: sam_multimask"),
        "{message}"
    );
    // The six default levels do not exist in the stand-in.
    let message = error(
        "mask_generator/semantic_sam",
        serde_json::json!({"model": folder("sam-analytic"), "levels_from": "sam_multimask"}),
    );
    assert!(message.contains("granularity level 4"), "{message}");
    // Missing folder.
    let message = error(
        "mask_generator/sam",
        serde_json::json!({"model": "/no/such/sam"}),
    );
    assert!(message.contains("/no/such/sam"), "{message}");
}

/// Copies a model folder and rewrites its manifest with `edit`.
fn edited_copy(name: &str, edit: impl Fn(String) -> String) -> tempfile::TempDir {
    let dir = tempfile::tempdir().expect("temp dir");
    for entry in std::fs::read_dir(models().join(name))
        .expect("model folder")
        .flatten()
    {
        std::fs::copy(entry.path(), dir.path().join(entry.file_name())).expect("copy");
    }
    let manifest = dir.path().join("model.yaml");
    let text = std::fs::read_to_string(&manifest).expect("manifest");
    std::fs::write(&manifest, edit(text)).expect("write manifest");
    dir
}

#[test]
fn mismatched_pairs_and_wrong_encoder_sizes_are_clear_errors() {
    let run = |dir: &tempfile::TempDir| {
        run_node(
            "mask_generator/sam",
            serde_json::json!({"model": dir.path().display().to_string(), "points_per_side": 2}),
            grey_frame(32, 32),
        )
        .expect_err("must fail")
    };
    // The decoder declares embeddings the encoder does not make.
    let dir = edited_copy("sam-analytic", |t| {
        t.replace("{name: image_embeddings, dtype: float32, shape: [1, 3, 16, 16]}\n      - {name: point_coords", "{name: image_embeddings, dtype: float32, shape: [1, 256, 64, 64]}\n      - {name: point_coords")
    });
    let message = run(&dir);
    assert!(
        message.contains("not a pair") && message.contains("image_embeddings"),
        "{message}"
    );
    // A decoder missing from the folder.
    let dir = edited_copy("sam-analytic", |t| {
        t.replace("task: sam_decoder", "task: semantic_sam")
    });
    let message = run(&dir);
    assert!(message.contains("sam_decoder"), "{message}");
    // The encoder's resolution disagrees with its input size.
    let dir = edited_copy("sam-analytic", |t| {
        t.replace("resolution: [64, 64]", "resolution: [32, 32]")
    });
    let message = run(&dir);
    assert!(
        message.contains("resolution") && message.contains("[1, 3, 32, 32]"),
        "{message}"
    );
    // Not square.
    let dir = edited_copy("sam-analytic", |t| {
        t.replace("resolution: [64, 64]", "resolution: [64, 48]")
    });
    let message = run(&dir);
    assert!(message.contains("square"), "{message}");
}

#[test]
fn a_folder_of_the_earlier_semantic_sam_contract_asks_for_a_re_export() {
    // Until this release a Semantic-SAM folder was SAM's encoder with a semantic_sam decoder
    // of SAM's inputs (the folder as tools/make_sam_analytic.py wrote it then).
    let dir = edited_copy("sam-analytic", |t| {
        t.replace("task: sam_decoder", "task: semantic_sam")
    });
    let message = run_node(
        "mask_generator/semantic_sam",
        serde_json::json!({"model": dir.path().display().to_string(), "points_per_side": 2}),
        grey_frame(32, 32),
    )
    .expect_err("must fail");
    assert!(
        message.contains("re-export") && message.contains("tools/export_semantic_sam.py"),
        "{message}"
    );
    // Its decoder under a Semantic-SAM encoder task: refused at the decoder's inputs.
    let dir = edited_copy("sam-analytic", |t| {
        t.replace("task: sam_encoder", "task: semantic_sam_encoder")
            .replace("task: sam_decoder", "task: semantic_sam")
    });
    let message = run_node(
        "mask_generator/semantic_sam",
        serde_json::json!({"model": dir.path().display().to_string(), "points_per_side": 2}),
        grey_frame(32, 32),
    )
    .expect_err("must fail");
    assert!(message.contains("re-export"), "{message}");
    // A Semantic-SAM encoder without its preprocessing described.
    let dir = edited_copy("semantic-sam-analytic", |t| {
        let start = t.find("      preprocess:").expect("preprocess line");
        let end = start + t[start..].find('\n').expect("line end") + 1;
        format!("{}{}", &t[..start], &t[end..]).replace("    extra:\n  - task", "  - task")
    });
    let message = run_node(
        "mask_generator/semantic_sam",
        serde_json::json!({"model": dir.path().display().to_string(), "points_per_side": 2}),
        grey_frame(32, 32),
    )
    .expect_err("must fail");
    assert!(message.contains("extra.preprocess"), "{message}");
}

#[test]
fn a_frame_the_encoder_cannot_take_is_an_error() {
    let mut frame = grey_frame(32, 32);
    frame.rgb.truncate(10);
    let message = run_node(
        "mask_generator/sam",
        serde_json::json!({"model": folder("sam-analytic"), "points_per_side": 2}),
        frame,
    )
    .expect_err("must fail");
    assert!(
        message.contains("32x32") && message.contains("10 bytes"),
        "{message}"
    );
}

/// The committed analytic models are what `tools/make_sam_analytic.py` writes.
#[test]
fn committed_analytic_models_match_their_generator() {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..");
    let python = std::env::var_os("CORE3D_PYTHON")
        .map(PathBuf::from)
        .unwrap_or_else(|| root.join(".venv/bin/python"));
    assert!(
        python.exists(),
        "{} not found: run scripts/setup (it creates .venv with the Python onnx package)",
        python.display()
    );
    let out = tempfile::tempdir().expect("temp dir");
    let status = std::process::Command::new(&python)
        .arg(root.join("tools/make_sam_analytic.py"))
        .arg("--out")
        .arg(out.path())
        .status()
        .expect("run the generator");
    assert!(
        status.success(),
        "tools/make_sam_analytic.py failed; run scripts/setup"
    );
    for folder in ["sam-analytic", "semantic-sam-analytic"] {
        for file in ["encoder.onnx", "decoder.onnx", "model.yaml"] {
            let made = std::fs::read(out.path().join(folder).join(file)).expect("generated");
            let committed = std::fs::read(models().join(folder).join(file)).expect("committed");
            assert!(
                made == committed,
                "{folder}/{file} differs from tools/make_sam_analytic.py's output"
            );
        }
    }
}
