//! OvSeg's preprocessing against OvSeg's own tensors: a one-off check on the reference dumps
//! that `tools/export_ovseg.py --check --ref-dir DIR` writes (OvSeg's `_preprocess_image` and
//! `VisionTransformer.forward` on one Replica crop), with the exported folder. Not in CI (it
//! needs torch and OvSeg to make the dumps):
//!   CORE3D_OVSEG_REF=/tmp/ovseg-ref-small CORE3D_OVSEG_MODEL=/tmp/ovseg-small-random \
//!     cargo test -p core3d-models --test it ovseg -- --ignored --nocapture

use core3d_api::Mask;
use core3d_models::clip::ovseg::{OvsegImageEncoder, OvsegPreprocess};
use core3d_models::manifest::Task;
use core3d_models::ops::embedder::{EmbedderSettings, MaskEncoder, SegmentEmbedder};
use core3d_models::SessionParams;
use core3d_models::{Manifest, SessionConfig};
use std::path::{Path, PathBuf};

/// The data of a little-endian `.npy` file (format 1 or 2) and its shape.
fn npy(path: &Path) -> (Vec<u8>, Vec<usize>) {
    let bytes = std::fs::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    assert_eq!(&bytes[..6], b"\x93NUMPY", "{}", path.display());
    let (header_len, start) = if bytes[6] == 1 {
        (u16::from_le_bytes([bytes[8], bytes[9]]) as usize, 10)
    } else {
        (
            u32::from_le_bytes([bytes[8], bytes[9], bytes[10], bytes[11]]) as usize,
            12,
        )
    };
    let header = std::str::from_utf8(&bytes[start..start + header_len]).expect("header");
    let shape_text = header
        .split("'shape': (")
        .nth(1)
        .and_then(|s| s.split(')').next())
        .expect("a shape");
    let shape = shape_text
        .split(',')
        .filter_map(|d| d.trim().parse().ok())
        .collect();
    (bytes[start + header_len..].to_vec(), shape)
}

fn f32s(bytes: &[u8]) -> Vec<f32> {
    bytes
        .chunks_exact(4)
        .map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
        .collect()
}

fn dir(var: &str) -> PathBuf {
    PathBuf::from(std::env::var_os(var).unwrap_or_else(|| panic!("set {var}")))
}

#[test]
#[ignore = "needs the dumps of tools/export_ovseg.py --check (CORE3D_OVSEG_REF, CORE3D_OVSEG_MODEL)"]
fn the_crop_and_the_embedding_match_ovsegs_own() {
    let (reference, folder) = (dir("CORE3D_OVSEG_REF"), dir("CORE3D_OVSEG_MODEL"));
    let (frame, frame_shape) = npy(&reference.join("frame_rgb_u8.npy"));
    let (mask_bits, _) = npy(&reference.join("mask_bool.npy"));
    let (height, width) = (frame_shape[0] as u32, frame_shape[1] as u32);
    let pixels: Vec<(u32, u32)> = mask_bits
        .iter()
        .enumerate()
        .filter(|(_, &b)| b != 0)
        .map(|(i, _)| (i as u32 % width, i as u32 / width))
        .collect();
    let mask = Mask::from_pixels(&pixels, 1.0, 1).expect("a mask");
    let manifest = Manifest::load(&folder).expect("the OvSeg folder");
    let spec = manifest
        .network(Task::ClipMaskedImage)
        .expect("clip_masked_image");
    let preprocess = OvsegPreprocess::from_spec(&manifest, spec).expect("preprocessing");
    let (pixel_len, mask_len) = preprocess.crop_len();
    let mut values = vec![0.0; pixel_len];
    let mut mask_input = vec![0.0; mask_len];
    preprocess.inputs(&frame, width, height, &mask, &mut values, &mut mask_input);
    let ovseg_values = f32s(&npy(&reference.join("ovseg_pixel_values.npy")).0);
    let ovseg_mask = f32s(&npy(&reference.join("ovseg_mask_input.npy")).0);
    assert_eq!(
        ovseg_values.len(),
        values.len(),
        "the reference pixel_values' size"
    );
    assert_eq!(
        ovseg_mask.len(),
        mask_input.len(),
        "the reference mask's size"
    );
    let differing = values
        .iter()
        .zip(&ovseg_values)
        .filter(|(a, b)| a.to_bits() != b.to_bits())
        .count();
    let largest = values
        .iter()
        .zip(&ovseg_values)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0f32, f32::max);
    println!(
        "pixel_values: {differing} of {} differ in bits, max abs diff {largest:e}",
        values.len()
    );
    assert!(largest < 1e-5, "max abs diff {largest}");
    assert_eq!(mask_input, ovseg_mask, "the resized mask");
    let mut encoder =
        OvsegImageEncoder::open(&manifest, &SessionConfig::default(), 4).expect("encoder");
    let embedding = &encoder
        .embed(&frame, width, height, &[&mask])
        .expect("embed")[0];
    let mut theirs = f32s(&npy(&reference.join("image_embeds_torch_ovseg.npy")).0);
    core3d_models::clip::l2_normalise(&mut theirs);
    let cosine = core3d_models::clip::cosine(embedding, &theirs);
    println!("embedding cosine with OvSeg's PyTorch forward: {cosine:.7}");
    assert!(cosine > 0.99999, "{cosine}");
}

fn tests_models() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../tests/models")
}

#[test]
fn the_tiny_ovseg_encoder_embeds_each_mask_and_refuses_bad_input() {
    let manifest = Manifest::load(&tests_models().join("ovseg")).expect("tests/models/ovseg");
    let mut encoder =
        OvsegImageEncoder::open(&manifest, &SessionConfig::default(), 2).expect("encoder");
    let (width, height) = (40u32, 30u32);
    let rgb: Vec<u8> = (0..width * height * 3)
        .map(|i| (i * 7 % 256) as u8)
        .collect();
    let rect = |x0: u32, y0: u32, x1: u32, y1: u32| {
        let pixels: Vec<(u32, u32)> = (y0..y1)
            .flat_map(|y| (x0..x1).map(move |x| (x, y)))
            .collect();
        Mask::from_pixels(&pixels, 1.0, 1).expect("mask")
    };
    let (a, b, c) = (rect(0, 0, 10, 10), rect(5, 5, 40, 12), rect(20, 20, 21, 30));
    // Three masks in batches of two: one unit vector each, and the same vector alone.
    let all = encoder
        .embed(&rgb, width, height, &[&a, &b, &c])
        .expect("embed");
    assert_eq!(all.len(), 3);
    for embedding in &all {
        assert_eq!(embedding.len(), encoder.dim());
        let norm: f32 = embedding.iter().map(|v| v * v).sum::<f32>().sqrt();
        assert!((norm - 1.0).abs() < 1e-5, "{norm}");
    }
    let alone = encoder.embed(&rgb, width, height, &[&b]).expect("embed");
    let cosine = core3d_models::clip::cosine(&alone[0], &all[1]);
    assert!(cosine > 0.999_999, "{cosine}");
    // The mask is an input: the same box with a hole embeds differently.
    let mut holed_pixels: Vec<(u32, u32)> = a.pixels().collect();
    holed_pixels.retain(|&(x, y)| !(3..7).contains(&x) || !(3..7).contains(&y));
    let holed = Mask::from_pixels(&holed_pixels, 1.0, 1).expect("mask");
    let other = encoder
        .embed(&rgb, width, height, &[&holed])
        .expect("embed");
    assert!(core3d_models::clip::cosine(&other[0], &all[0]) < 0.999_999);
    // Bad input: an image of the wrong size, a mask outside the frame.
    let error = encoder.embed(&rgb[..10], width, height, &[&a]).unwrap_err();
    assert!(error.to_string().contains("10 bytes"), "{error}");
    let outside = rect(35, 25, 45, 28);
    assert!(encoder.embed(&rgb, width, height, &[&outside]).is_err());
}

#[test]
fn the_ovseg_encoder_needs_an_ovseg_folder() {
    let settings = EmbedderSettings {
        session: SessionParams {
            model: tests_models().join("clip-tiny").display().to_string(),
            ..SessionParams::default()
        },
        ..EmbedderSettings::default()
    };
    let error = SegmentEmbedder::open_ovseg(settings)
        .err()
        .expect("a plain CLIP folder is refused");
    assert!(error.to_string().contains("clip_masked_image"), "{error}");
    assert_eq!(MaskEncoder::default(), MaskEncoder::Clip);
}
