//! `core3d bench embed`: the crop embedder on a full-size ViT-B/32-shaped image encoder with
//! random weights (written on demand by `tools/make_bench_vit.py` into
//! `target/bench-models/`, never committed). Reports crops/s at batch 1 vs 32, the share of the
//! embedder's wall time spent outside onnxruntime's `run`, 1 vs 2 replicas of the embedder's
//! per-frame call, and core3d's crops/s against onnxruntime-python running the same model on
//! the same preprocessed batch (rounds interleaved, medians compared).

use anyhow::{bail, Context, Result};
use core3d_api::Mask;
use core3d_models::clip::context::{ContextEmbedder, ContextParams, CropSet};
use core3d_models::clip::ClipImageEncoder;
use core3d_models::{Manifest, SessionConfig};
use std::fmt::Write as _;
use std::io::{BufRead, BufReader, Write as _};
use std::path::{Path, PathBuf};
use std::process::{Child, ChildStdout, Command, Stdio};
use std::time::Instant;

const BATCH: usize = 32;
const CROPS: usize = 64;
const WIDTH: u32 = 640;
const HEIGHT: u32 = 480;

fn repo_root() -> PathBuf {
    std::env::var_os("CORE3D_ROOT")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")))
}

fn python() -> Result<PathBuf> {
    let python = std::env::var_os("CORE3D_PYTHON")
        .map(PathBuf::from)
        .unwrap_or_else(|| repo_root().join(".venv/bin/python"));
    let ok = Command::new(&python)
        .args(["-c", "import onnx, onnxruntime, numpy"])
        .output()
        .is_ok_and(|o| o.status.success());
    if !ok {
        bail!(
            "{} cannot import onnx, onnxruntime and numpy: run scripts/setup",
            python.display()
        );
    }
    Ok(python)
}

fn bench_model() -> Result<PathBuf> {
    let folder = repo_root().join("target/bench-models/vit-b-32-shaped");
    if !folder.join("model.yaml").is_file() {
        let status = Command::new(python()?)
            .arg(repo_root().join("tools/make_bench_vit.py"))
            .arg(&folder)
            .status()
            .context("cannot run tools/make_bench_vit.py")?;
        if !status.success() {
            bail!("tools/make_bench_vit.py failed");
        }
    }
    Ok(folder)
}

fn encoder(manifest: &Manifest, batch: usize) -> Result<ClipImageEncoder> {
    Ok(ClipImageEncoder::open(
        manifest,
        &SessionConfig {
            intra_op_threads: 1,
            ..Default::default()
        },
        batch,
    )?)
}

/// A textured frame and `count` masks of assorted sizes spread over it.
fn scene(count: usize) -> (Vec<u8>, Vec<Mask>) {
    let rgb: Vec<u8> = (0..WIDTH * HEIGHT)
        .flat_map(|i| [(i % 251) as u8, (i / 640 % 241) as u8, (i * 7 % 239) as u8])
        .collect();
    let masks = (0..count as u32)
        .filter_map(|i| {
            let (x0, y0) = (20 + (i * 53) % 500, 20 + (i * 31) % 360);
            let (w, h) = (20 + (i * 17) % 100, 20 + (i * 13) % 90);
            let pixels: Vec<(u32, u32)> = (y0..(y0 + h).min(HEIGHT))
                .flat_map(|y| (x0..(x0 + w).min(WIDTH)).map(move |x| (x, y)))
                .collect();
            Mask::from_pixels(&pixels, 1.0, 0)
        })
        .collect();
    (rgb, masks)
}

fn crops_per_second(crops: usize, seconds: f64) -> f64 {
    crops as f64 / seconds.max(1e-9)
}

pub fn embed() -> Result<String> {
    let folder = bench_model()?;
    let manifest = Manifest::load(&folder)?;
    let mut report = String::new();
    let _ = writeln!(report, "embed: ViT-B/32-shaped image encoder (random weights, 224x224, D 512), 1 intra-op thread per replica; {}", super::machine());

    // Batch 1 vs batch 32 on the same preprocessed crops.
    let mut single = encoder(&manifest, 1)?;
    let crop_len = single.crop_len();
    let (rgb, masks) = scene(CROPS / 5 + 1);
    let params = ContextParams::default();
    let mut pixels = vec![0.0f32; CROPS * crop_len];
    for (index, slot) in pixels.chunks_exact_mut(crop_len).enumerate() {
        let mask = &masks[index / 5 % masks.len()];
        let bbox = params.boxes(mask.bbox, WIDTH, HEIGHT)[index % 5];
        single.preprocess_region(
            &rgb,
            WIDTH,
            bbox,
            mask,
            core3d_models::clip::crops::Zeroing::None,
            slot,
        );
    }
    single.embed_preprocessed(&pixels[..crop_len], 1)?; // warm-up
    let few = BATCH;
    let started = Instant::now();
    single.embed_preprocessed(&pixels[..few * crop_len], few)?;
    let batch1 = crops_per_second(few, started.elapsed().as_secs_f64());
    let mut batched = encoder(&manifest, BATCH)?;
    batched.embed_preprocessed(&pixels[..BATCH * crop_len], BATCH)?; // warm-up
    let started = Instant::now();
    batched.embed_preprocessed(&pixels, CROPS)?;
    let batch32 = crops_per_second(CROPS, started.elapsed().as_secs_f64());
    let _ = writeln!(
        report,
        "  batch 1: {batch1:.1} crops/s; batch {BATCH}: {batch32:.1} crops/s; ratio {:.2}",
        batch32 / batch1
    );

    // The whole embedder path (five crops per mask, preprocessing, batching) vs time in `run`.
    let mut embedder = ContextEmbedder {
        encoder: encoder(&manifest, BATCH)?,
        crop_set: CropSet::Context(params),
    };
    let mask_refs: Vec<&Mask> = masks.iter().take(CROPS / 5).collect();
    let run_before = embedder.encoder.session().run_time();
    let started = Instant::now();
    embedder.embed(&rgb, WIDTH, HEIGHT, &mask_refs)?;
    let wall = started.elapsed().as_secs_f64();
    let in_run = (embedder.encoder.session().run_time() - run_before).as_secs_f64();
    let crops = mask_refs.len() * 5;
    let _ = writeln!(
        report,
        "  embedder: {crops} crops in {wall:.2} s ({:.1} crops/s); outside onnxruntime run: {:.1}% (target <= 5%)",
        crops_per_second(crops, wall),
        100.0 * (wall - in_run) / wall
    );

    // 1 vs 2 replicas of the embedder node's per-frame call (`ContextEmbedder::embed`: five
    // crops per mask, preprocessing, batches through onnxruntime): one replica embeds all the
    // masks, then two replicas (each its own session, one thread each) half of them each.
    let mut replicas: Vec<ContextEmbedder> = (0..2)
        .map(|_| {
            Ok(ContextEmbedder {
                encoder: encoder(&manifest, BATCH)?,
                crop_set: CropSet::Context(params),
            })
        })
        .collect::<Result<_>>()?;
    replicas[0].embed(&rgb, WIDTH, HEIGHT, &mask_refs[..1])?; // warm-up
    replicas[1].embed(&rgb, WIDTH, HEIGHT, &mask_refs[..1])?;
    let started = Instant::now();
    replicas[0].embed(&rgb, WIDTH, HEIGHT, &mask_refs)?;
    let one = crops_per_second(crops, started.elapsed().as_secs_f64());
    let (first_masks, second_masks) = mask_refs.split_at(mask_refs.len() / 2);
    let started = Instant::now();
    std::thread::scope(|scope| -> Result<()> {
        let (first, second) = replicas.split_at_mut(1);
        let rgb = &rgb;
        let handle =
            scope.spawn(move || first[0].embed(rgb, WIDTH, HEIGHT, first_masks).map(|_| ()));
        second[0].embed(rgb, WIDTH, HEIGHT, second_masks)?;
        handle
            .join()
            .map_err(|_| anyhow::anyhow!("replica thread panicked"))??;
        Ok(())
    })?;
    let two = crops_per_second(crops, started.elapsed().as_secs_f64());
    let _ = writeln!(
        report,
        "  replicas (embedder path, preprocessing included, {crops} crops of {} masks): 1 = {one:.1} crops/s, 2 = {two:.1} crops/s; speed-up {:.2}",
        mask_refs.len(),
        two / one
    );

    // onnxruntime-python on the same preprocessed batch, same threads: ROUNDS rounds of CROPS
    // crops per side, interleaved (core3d, python, core3d, python, ...) so that a change of
    // load hits both sides; each side's median compared.
    let mut python = PythonRunner::start(&folder.join("image.onnx"), &pixels)?;
    let mut core3d_rounds = Vec::with_capacity(ROUNDS);
    let mut python_rounds = Vec::with_capacity(ROUNDS);
    for _ in 0..ROUNDS {
        let started = Instant::now();
        batched.embed_preprocessed(&pixels, CROPS)?;
        core3d_rounds.push(crops_per_second(CROPS, started.elapsed().as_secs_f64()));
        python_rounds.push(python.round()?);
    }
    python.finish()?;
    let (core3d_rate, python_rate) = (median(&core3d_rounds), median(&python_rounds));
    let _ = writeln!(
        report,
        "  onnxruntime-python: {python_rate:.1} crops/s at batch {BATCH} (median of {ROUNDS} rounds of {CROPS}, interleaved with core3d's: {}); core3d {core3d_rate:.1} ({}); core3d/python {:.2} (target >= 0.95)",
        rates_text(&python_rounds),
        rates_text(&core3d_rounds),
        core3d_rate / python_rate
    );
    Ok(report)
}

const ROUNDS: usize = 3;

fn median(values: &[f64]) -> f64 {
    let mut sorted = values.to_vec();
    sorted.sort_by(f64::total_cmp);
    sorted.get(sorted.len() / 2).copied().unwrap_or(0.0)
}

fn rates_text(values: &[f64]) -> String {
    values
        .iter()
        .map(|v| format!("{v:.1}"))
        .collect::<Vec<_>>()
        .join(", ")
}

/// onnxruntime-python kept running on the bench's crops: each line "round" on its stdin runs
/// one timed round over all the crops in batches of BATCH and answers its crops/s.
struct PythonRunner {
    child: Child,
    stdout: BufReader<ChildStdout>,
    dir: PathBuf,
}

const PYTHON_ROUNDS: &str = r#"
import sys, time, numpy as np, onnxruntime as ort
model, path, batch = sys.argv[1], sys.argv[2], int(sys.argv[3])
options = ort.SessionOptions(); options.intra_op_num_threads = 1
session = ort.InferenceSession(model, options, providers=['CPUExecutionProvider'])
x = np.fromfile(path, dtype='<f4').reshape(-1, 3, 224, 224)
session.run(None, {'pixel_values': x[:batch]})
print('ready', flush=True)
for line in sys.stdin:
    started = time.perf_counter()
    for start in range(0, x.shape[0], batch):
        session.run(None, {'pixel_values': x[start:start + batch]})
    print(x.shape[0] / (time.perf_counter() - started), flush=True)
"#;

impl PythonRunner {
    /// Starts the process, loads the model and warms it up (one batch).
    fn start(model: &Path, crops: &[f32]) -> Result<Self> {
        let dir = tempfile_dir()?;
        let input = dir.join("crops.f32");
        let bytes: Vec<u8> = crops.iter().flat_map(|v| v.to_le_bytes()).collect();
        std::fs::write(&input, bytes)?;
        let mut child = Command::new(python()?)
            .args(["-c", PYTHON_ROUNDS])
            .arg(model)
            .arg(&input)
            .arg(BATCH.to_string())
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .spawn()
            .context("cannot start onnxruntime-python")?;
        let stdout = child
            .stdout
            .take()
            .context("onnxruntime-python has no stdout")?;
        let mut runner = Self {
            child,
            stdout: BufReader::new(stdout),
            dir,
        };
        let ready = runner.read_line()?;
        if ready != "ready" {
            bail!("onnxruntime-python did not start: {ready:?}");
        }
        Ok(runner)
    }

    fn read_line(&mut self) -> Result<String> {
        let mut line = String::new();
        if self.stdout.read_line(&mut line)? == 0 {
            bail!("onnxruntime-python exited early (its error is above)");
        }
        Ok(line.trim().to_string())
    }

    /// One timed round; its crops/s.
    fn round(&mut self) -> Result<f64> {
        let stdin = self
            .child
            .stdin
            .as_mut()
            .context("onnxruntime-python has no stdin")?;
        stdin.write_all(b"round\n")?;
        stdin.flush()?;
        let line = self.read_line()?;
        line.parse::<f64>()
            .with_context(|| format!("onnxruntime-python answered {line:?}"))
    }

    /// Closes its stdin and waits for it to exit.
    fn finish(mut self) -> Result<()> {
        drop(self.child.stdin.take());
        let status = self.child.wait()?;
        if !status.success() {
            bail!("onnxruntime-python failed ({status})");
        }
        Ok(())
    }
}

impl Drop for PythonRunner {
    fn drop(&mut self) {
        drop(self.child.stdin.take());
        let _ = self.child.wait();
        let _ = std::fs::remove_dir_all(&self.dir);
    }
}

fn tempfile_dir() -> Result<PathBuf> {
    let dir = std::env::temp_dir().join(format!("core3d-bench-embed-{}", std::process::id()));
    std::fs::create_dir_all(&dir)?;
    Ok(dir)
}
