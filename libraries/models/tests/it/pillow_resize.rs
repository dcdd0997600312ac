//! The crop preprocessing (zero padding to a centred square, bicubic resize, 8-bit rounding,
//! normalisation) against an independent implementation: Pillow's zero canvas, paste centred,
//! `resize(BICUBIC)` and normalise, in the project venv (scripts/setup installs Pillow). The
//! 8-bit values agree exactly (float noise only); before the resampler rounded between its two
//! passes as Pillow does, a Replica crop was up to 2 steps off. SAM's preprocessing
//! (`ResizeLongestSide`: torchvision's resize of a PIL image = Pillow BILINEAR) is checked the
//! same way, byte for byte (before, the `image` crate's triangle filter resized for SAM, and one
//! random-weight vit_b mask pair had pixel IoU 0.71 with PyTorch's; see docs/models.md).

use crate::support::*;
use core3d_models::clip::crops::preprocess_into;
use core3d_models::sam::preprocess::{preprocess, resized_shape};
use core3d_models::sam::semantic::{encoder_input, SemanticSamPreprocess};

const MEAN: [f32; 3] = [0.481_454_66, 0.457_827_5, 0.408_210_73];
const STD: [f32; 3] = [0.268_629_54, 0.261_302_6, 0.275_777_1];

fn replica_frame() -> image::RgbImage {
    image::open(repo_root().join("examples/data/replica-office0-4f/results/frame000000.jpg"))
        .unwrap()
        .to_rgb8()
}

/// Runs a Python `script` with `args` in the project venv (Pillow from scripts/setup) and
/// reads the JSON it prints.
fn run_pillow<T: serde::de::DeserializeOwned>(script: &str, args: &[&str]) -> T {
    let printed = run_python_script(script, args, " (Pillow comes from scripts/setup)");
    serde_json::from_slice(&printed).unwrap()
}

#[test]
fn preprocessing_matches_pillow_to_the_8bit_value() {
    let frame = replica_frame();
    let dir = tempfile::tempdir().unwrap();
    // Wide, tall, upscaled and square crops of a real frame.
    let boxes = [
        (100u32, 50u32, 250u32, 100u32),
        (0, 0, 300, 250),
        (400, 200, 20, 13),
        (600, 300, 90, 180),
    ];
    let mut steps = Vec::new();
    for (i, &(x, y, w, h)) in boxes.iter().enumerate() {
        let crop = image::imageops::crop_imm(&frame, x, y, w, h).to_image();
        let png = dir.path().join(format!("crop{i}.png"));
        crop.save(&png).unwrap();
        let mut ours = vec![0.0f32; 3 * 32 * 32];
        preprocess_into(&crop, [32, 32], MEAN, STD, &mut ours);
        let raw = dir.path().join(format!("crop{i}.f32"));
        let bytes: Vec<u8> = ours.iter().flat_map(|v| v.to_le_bytes()).collect();
        std::fs::write(&raw, bytes).unwrap();
        let script = r#"
import sys, json, numpy as np
from PIL import Image
png, raw = sys.argv[1:3]
mean = np.array([0.48145466, 0.4578275, 0.40821073])
std = np.array([0.26862954, 0.26130258, 0.27577711])
crop = Image.open(png).convert('RGB')
w, h = crop.size
side = max(w, h)
canvas = Image.new('RGB', (side, side), (0, 0, 0))
canvas.paste(crop, ((side - w) // 2, (side - h) // 2))
small = np.asarray(canvas.resize((32, 32), Image.BICUBIC), dtype=np.float64) / 255.0
want = ((small - mean) / std).transpose(2, 0, 1)
got = np.fromfile(raw, dtype='<f4').reshape(3, 32, 32).astype(np.float64)
diff = np.abs(got - want) * std[:, None, None] * 255.0
print(json.dumps([float(diff.max()), float(diff.mean())]))
"#;
        let step: [f64; 2] = run_pillow(script, &[png.to_str().unwrap(), raw.to_str().unwrap()]);
        steps.push(step);
    }
    eprintln!("[max, mean] difference from Pillow in 8-bit steps per crop: {steps:?}");
    for ((x, y, w, h), [max, mean]) in boxes.iter().zip(&steps) {
        assert!(
            *max < 0.01,
            "crop {w}x{h} at ({x},{y}): max {max} steps from Pillow"
        );
        assert!(
            *mean < 1e-3,
            "crop {w}x{h} at ({x},{y}): mean {mean} steps from Pillow"
        );
    }
}

#[test]
fn sam_preprocessing_matches_pillow_bilinear_byte_for_byte() {
    let frame = replica_frame();
    let dir = tempfile::tempdir().unwrap();
    let small = image::imageops::crop_imm(&frame, 500, 300, 50, 31).to_image();
    // SAM's 1024 from 1200 x 680, an odd shrink, and an enlargement of a small crop.
    let cases = [(&frame, 1024u32), (&frame, 333), (&small, 64)];
    for (i, (picture, target)) in cases.into_iter().enumerate() {
        let (width, height) = picture.dimensions();
        let png = dir.path().join(format!("sam{i}.png"));
        picture.save(&png).unwrap();
        // mean 0, std 1: the tensor holds v / 255.
        let tensor = preprocess(picture.as_raw(), width, height, target, [0.0; 3], [1.0; 3])
            .expect("preprocess");
        let (new_h, new_w) = resized_shape(height, width, target);
        let plane = (target * target) as usize;
        let mut ours = Vec::with_capacity((new_w * new_h * 3) as usize);
        for y in 0..new_h as usize {
            for x in 0..new_w as usize {
                for c in 0..3 {
                    let v = tensor[c * plane + y * target as usize + x] * 255.0;
                    ours.push(v.round() as u8);
                }
            }
        }
        let raw = dir.path().join(format!("sam{i}.u8"));
        std::fs::write(&raw, &ours).unwrap();
        let script = r#"
import sys, json, numpy as np
from PIL import Image
png, raw, w, h = sys.argv[1], sys.argv[2], int(sys.argv[3]), int(sys.argv[4])
want = np.asarray(Image.open(png).convert('RGB').resize((w, h), Image.BILINEAR)).astype(np.int32)
got = np.fromfile(raw, dtype=np.uint8).reshape(h, w, 3).astype(np.int32)
diff = np.abs(got - want)
print(json.dumps([int(diff.max()), int((diff > 0).sum())]))
"#;
        let [max, count]: [u64; 2] = run_pillow(
            script,
            &[
                png.to_str().unwrap(),
                raw.to_str().unwrap(),
                &new_w.to_string(),
                &new_h.to_string(),
            ],
        );
        assert_eq!(
            [max, count],
            [0, 0],
            "{width}x{height} -> {new_w}x{new_h}: max step and values off Pillow"
        );
        // The padding right of and below the resized image stays 0.
        assert_eq!(tensor[plane - 1], 0.0);
    }
}

/// Semantic-SAM's `prepare_image` (torchvision's `Resize(640, BICUBIC)` of a PIL image: the
/// short side to 640, the long side truncated, Pillow's BICUBIC) against core3d's
/// `encoder_input`, byte for byte, on the Replica frame (1200 x 680 -> 1129 x 640), a portrait
/// crop and an enlargement.
#[test]
fn semantic_sam_preprocessing_matches_pillow_bicubic_byte_for_byte() {
    let frame = replica_frame();
    let dir = tempfile::tempdir().unwrap();
    let portrait = image::imageops::crop_imm(&frame, 300, 0, 400, 600).to_image();
    let small = image::imageops::crop_imm(&frame, 500, 300, 60, 40).to_image();
    let preprocess = SemanticSamPreprocess {
        resize: "short_side".into(),
        short_side: 640,
        interpolation: "bicubic".into(),
        size_divisibility: 32,
        // mean 0, std 1: the tensor holds the 8-bit values.
        pixel_mean: [0.0; 3],
        pixel_std: [1.0; 3],
        image_size: None,
    };
    for (i, picture) in [&frame, &portrait, &small].into_iter().enumerate() {
        let (width, height) = picture.dimensions();
        let png = dir.path().join(format!("ssam{i}.png"));
        picture.save(&png).unwrap();
        let (tensor, (new_h, new_w)) =
            encoder_input(picture.as_raw(), width, height, &preprocess, (1200, 1200))
                .expect("preprocess");
        let plane = 1200 * 1200;
        let mut ours = Vec::with_capacity((new_w * new_h * 3) as usize);
        for y in 0..new_h as usize {
            for x in 0..new_w as usize {
                for c in 0..3 {
                    ours.push(tensor[c * plane + y * 1200 + x] as u8);
                }
            }
        }
        let raw = dir.path().join(format!("ssam{i}.u8"));
        std::fs::write(&raw, &ours).unwrap();
        let script = r#"
import sys, json, numpy as np
from PIL import Image
png, raw = sys.argv[1], sys.argv[2]
image = Image.open(png).convert('RGB')
w, h = image.size
short, long = (w, h) if w <= h else (h, w)
new_short, new_long = 640, int(640 * long / short)
size = (new_short, new_long) if w <= h else (new_long, new_short)
want = np.asarray(image.resize(size, Image.BICUBIC)).astype(np.int32)
got = np.fromfile(raw, dtype=np.uint8).reshape(want.shape).astype(np.int32)
diff = np.abs(got - want)
print(json.dumps([size[0], size[1], int(diff.max()), int((diff > 0).sum())]))
"#;
        let [w, h, max, count]: [u64; 4] =
            run_pillow(script, &[png.to_str().unwrap(), raw.to_str().unwrap()]);
        assert_eq!(
            [w, h],
            [new_w as u64, new_h as u64],
            "torchvision's output size"
        );
        assert_eq!(
            [max, count],
            [0, 0],
            "{width}x{height} -> {new_w}x{new_h}: max step and values off Pillow"
        );
    }
}
