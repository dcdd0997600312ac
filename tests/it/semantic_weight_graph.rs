//! graphs/clip-geometric.yaml with the tiny CLIP models: the semantic weight w_s that the
//! embedder attaches to each refined segment is the paper's (appendix "Mask Merging": the
//! highest cosine similarity of the segment's embedding to the class texts, floored), and the
//! merger weighs each view by w_d * w_s * w_p and averages embeddings with those weights. A
//! probe on the embedder's output sees what the merger receives; the expected values are
//! computed here, independently of the operators' code.

use crate::common;

use crate::common::root;
use core3d::graph::{apply_set, parse_graph_file, parse_set, validate, NodeSpec};
use core3d_api::{
    Input, NodeInstance, Operator, OperatorDescriptor, OperatorError, Outputs, PortSpec, Segments3D,
};
use std::sync::{Arc, Mutex};

type Seen = Arc<Mutex<Vec<Arc<Segments3D>>>>;

struct Probe(Seen);

impl Operator for Probe {
    fn process(&mut self, input: &Input, _outputs: &mut Outputs<'_>) -> Result<(), OperatorError> {
        let segments = input.get::<Segments3D>()?;
        self.0.lock().unwrap().push(segments);
        Ok(())
    }
}

#[derive(Clone, Debug, Default, serde::Serialize, serde::Deserialize, core3d_api::ParamDocs)]
#[serde(default, deny_unknown_fields)]
struct NoParams {}

impl core3d_api::Params for NoParams {}

/// The paper's depth weight (alpha 0.5, full weight from 1.5 m to 2.5 m).
fn depth_weight(depth: f32) -> f64 {
    let d = depth as f64;
    if d < 1.5 {
        (-0.5 * (1.5 - d)).exp()
    } else if d <= 2.5 {
        1.0
    } else {
        (-0.5 * (d - 2.5)).exp()
    }
}

fn unit(v: &[f64]) -> Vec<f64> {
    let norm = v.iter().map(|x| x * x).sum::<f64>().sqrt();
    v.iter().map(|x| x / norm).collect()
}

#[test]
fn semantic_weight_reaches_the_merger_as_the_appendix_defines_it() {
    let model = "tests/models/clip-tiny";
    let mut spec = parse_graph_file(&root().join("graphs/clip-geometric.yaml")).unwrap();
    let sets: Vec<_> = [
        format!("embed.model={model}"),
        format!("label.model={model}"),
        format!(
            "frames.path={}",
            root().join("examples/data/replica-office0-4f").display()
        ),
    ]
    .iter()
    .map(|s| parse_set(s).unwrap())
    .collect();
    apply_set(&mut spec, &sets).unwrap();
    spec.nodes
        .push(NodeSpec::new("probe", "test/segments_probe").input("segments", "embed/segments"));
    let seen: Seen = Arc::default();
    let mut registry = core3d::builtin::registry();
    let probe_seen = seen.clone();
    registry
        .register(
            OperatorDescriptor::new::<NoParams, _>(
                "test/segments_probe",
                "records",
                move |_, _| Ok(NodeInstance::Operator(Box::new(Probe(probe_seen.clone())))),
            )
            .input(PortSpec::of::<Segments3D>("segments", "embedded segments")),
        )
        .unwrap();
    let graph = validate(&spec, &registry).unwrap();
    let out = tempfile::tempdir().unwrap();
    // Model folders in the params are relative to the repository root.
    std::env::set_current_dir(root()).unwrap();
    common::run_into(&graph, out.path());

    // The class texts: the shipped ScanNet200 names in the default prompt, through the text
    // network, L2-normalised here.
    let manifest = core3d_models::Manifest::load(&root().join(model)).unwrap();
    let mut text =
        core3d_models::clip::ClipTextEncoder::open(&manifest, &Default::default(), 64).unwrap();
    let prompts: Vec<String> =
        core3d_models::classes::parse_classes(core3d_models::classes::SCANNET200)
            .iter()
            .map(|c| format!("a photo of a {c}"))
            .collect();
    assert!(prompts.len() >= 150, "{} classes", prompts.len());
    let texts: Vec<Vec<f64>> = text
        .embed(&prompts)
        .unwrap()
        .iter()
        .map(|t| unit(&t.iter().map(|&v| v as f64).collect::<Vec<_>>()))
        .collect();

    let frames = seen.lock().unwrap().clone();
    assert_eq!(frames.len(), 4, "one message per bundled frame");
    // (frame, bbox, pixels) -> (w = w_d * w_s * w_p, embedding) of each segment.
    let mut expected_views = Vec::new();
    let mut below_one = 0;
    for frame in &frames {
        for segment in &frame.segments {
            let embedding: Vec<f64> = segment
                .embedding
                .as_ref()
                .expect("every refined segment is embedded")
                .0
                .iter()
                .map(|&v| v as f64)
                .collect();
            let best = texts
                .iter()
                .map(|t| t.iter().zip(&embedding).map(|(a, b)| a * b).sum::<f64>())
                .fold(f64::NEG_INFINITY, f64::max);
            let w_s = best.max(1e-3);
            assert!(
                (segment.semantic_weight as f64 - w_s).abs() < 1e-5,
                "w_s {} vs max cosine {best}",
                segment.semantic_weight
            );
            below_one += usize::from(w_s < 0.999);
            let weight = depth_weight(segment.mean_depth_m) * w_s * segment.pixel_count as f64;
            expected_views.push((
                frame.camera.frame_index,
                segment.mask.bbox,
                segment.pixel_count,
                weight,
                embedding,
            ));
        }
    }
    assert!(
        expected_views.len() >= 8,
        "{} segments",
        expected_views.len()
    );
    assert!(
        below_one > 0,
        "w_s never differs from 1: the check would not see it"
    );

    // The merger: each view's weight, and each object's embedding as the weighted mean.
    let map = core3d_operators::map_writer::read_map(out.path()).unwrap();
    assert!(!map.objects.is_empty());
    let mut matched = 0;
    for object in &map.objects {
        let dim = expected_views[0].4.len();
        let mut sum = vec![0.0f64; dim];
        for view in &object.views {
            let (.., weight, embedding) = expected_views
                .iter()
                .find(|(frame, bbox, pixels, ..)| {
                    *frame == view.frame_index && *bbox == view.bbox && *pixels == view.pixel_count
                })
                .unwrap_or_else(|| panic!("view {view:?} is no probed segment"));
            assert!(
                ((view.weight as f64) - weight).abs() <= 1e-4 * weight.max(1.0),
                "view weight {} vs w_d * w_s * w_p = {weight}",
                view.weight
            );
            for (s, e) in sum.iter_mut().zip(embedding) {
                *s += weight * e;
            }
            matched += 1;
        }
        let expected = unit(&sum);
        let got = &object.embedding.as_ref().unwrap().0;
        for (g, e) in got.iter().zip(&expected) {
            assert!(((*g as f64) - e).abs() < 1e-4, "object {}", object.id);
        }
    }
    // Segments of objects below the merger's min_points / min_views leave no view; all others
    // are views of exactly one object.
    assert!(
        matched <= expected_views.len() && matched * 10 >= expected_views.len() * 9,
        "{matched} views of {} segments",
        expected_views.len()
    );
}
