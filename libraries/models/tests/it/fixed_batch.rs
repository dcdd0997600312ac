//! Networks exported with a fixed batch axis: the encoders pad the last, partial batch and
//! keep only the real rows.

use crate::support::*;
use core3d_models::clip::{ClipImageEncoder, ClipTextEncoder};
use core3d_models::{Manifest, SessionConfig};

/// A copy of clip-tiny whose networks take exactly 4 rows, manifest and checksums to match.
fn fixed_batch_copy() -> tempfile::TempDir {
    let dir = copy_clip_tiny();
    let script = r#"
import sys, re, hashlib, onnx
d = sys.argv[1]
text = open(f'{d}/model.yaml').read()
for name in ['image.onnx', 'text.onnx']:
    model = onnx.load(f'{d}/{name}')
    for value in list(model.graph.input) + list(model.graph.output):
        value.type.tensor_type.shape.dim[0].dim_value = 4
    onnx.save(model, f'{d}/{name}')
    digest = hashlib.sha256(open(f'{d}/{name}', 'rb').read()).hexdigest()
    text = re.sub(r'(path: %s\s+sha256: )[0-9a-f]+' % re.escape(name), r'\g<1>' + digest, text)
open(f'{d}/model.yaml', 'w').write(text.replace('shape: [N, ', 'shape: [4, '))
"#;
    run_python_script(script, &[dir.path().to_str().unwrap()], "");
    dir
}

#[test]
fn fixed_batch_axis_pads_the_last_batch() {
    let fixed_dir = fixed_batch_copy();
    let fixed = Manifest::load(fixed_dir.path()).unwrap();
    let dynamic = Manifest::load(&clip_tiny()).unwrap();
    let config = SessionConfig::default();

    let mut fixed_image = ClipImageEncoder::open(&fixed, &config, 32).unwrap();
    assert_eq!(fixed_image.batch_size(), 4, "the network's batch axis wins");
    let mut image = ClipImageEncoder::open(&dynamic, &config, 32).unwrap();
    let crop_len = image.crop_len();
    // 5 crops: one full batch of 4 and a partial batch of 1.
    let pixels: Vec<f32> = (0..5 * crop_len)
        .map(|i| ((i * 7919) % 1000) as f32 / 500.0 - 1.0)
        .collect();
    let got = fixed_image.embed_preprocessed(&pixels, 5).unwrap();
    let want = image.embed_preprocessed(&pixels, 5).unwrap();
    assert_eq!(got.len(), 5);
    for (g, w) in got.iter().zip(&want) {
        assert!(max_abs_diff(g, w) < 1e-5);
    }

    let mut fixed_text = ClipTextEncoder::open(&fixed, &config, 32).unwrap();
    let mut text = ClipTextEncoder::open(&dynamic, &config, 32).unwrap();
    let prompts: Vec<String> = ["chair", "table", "lamp", "sofa", "plant", "book"]
        .iter()
        .map(|name| format!("a photo of a {name}"))
        .collect();
    let got = fixed_text.embed(&prompts).unwrap();
    let want = text.embed(&prompts).unwrap();
    assert_eq!(got.len(), 6);
    for (g, w) in got.iter().zip(&want) {
        assert!(max_abs_diff(g, w) < 1e-5);
    }
}
