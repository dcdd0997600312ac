//! The LLM client against a real OpenAI-compatible server: llama.cpp's Python server with a
//! small packaged model (docs/llm-server.md has the setup). Building llama.cpp takes most of an
//! hour on 2 cores, so CI leaves this out; run it with
//!
//! ```sh
//! CORE3D_LLAMA_PYTHON=~/venv-llama/bin/python CORE3D_LLAMA_GGUF=~/venv-llama/gemma3-270m-q4_k_m.gguf \
//!     cargo test --release --test llm_server -- --ignored --nocapture
//! ```
//!
//! What it proves: every request of `eval sr3d --set parser=llm` ends before the client's
//! timeout (the requests carry `max_tokens`, so a model that ignores the format still stops),
//! and every query gets an answer, from the LLM's parse or from the deterministic fallback.

mod common;

use common::root;
use std::io::{Read, Write};
use std::net::{TcpListener, TcpStream};
use std::path::PathBuf;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

/// Queries taken from the scene: enough to see several requests, few enough for a slow machine.
const QUERIES: usize = 4;
/// The client's per-request timeout in this test (seconds).
const REQUEST_TIMEOUT_S: f64 = 120.0;

struct Server(Child);

impl Drop for Server {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

fn env_path(name: &str) -> PathBuf {
    PathBuf::from(std::env::var_os(name).unwrap_or_else(|| {
        panic!("{name} is not set: see docs/llm-server.md for the server's setup")
    }))
}

fn free_port() -> u16 {
    TcpListener::bind("127.0.0.1:0")
        .and_then(|listener| listener.local_addr())
        .map(|address| address.port())
        .expect("a free port on 127.0.0.1")
}

/// True once `GET /v1/models` answers with HTTP 200.
fn answers(port: u16) -> bool {
    let Ok(mut stream) = TcpStream::connect(("127.0.0.1", port)) else {
        return false;
    };
    let request =
        format!("GET /v1/models HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\nConnection: close\r\n\r\n");
    if stream.write_all(request.as_bytes()).is_err() {
        return false;
    }
    let mut reply = String::new();
    let _ = stream.read_to_string(&mut reply);
    reply.starts_with("HTTP/1.1 200")
}

#[test]
#[ignore = "needs llama.cpp's server: CORE3D_LLAMA_PYTHON and CORE3D_LLAMA_GGUF (docs/llm-server.md)"]
fn the_llm_parser_gets_an_answer_for_every_query_from_a_real_server() {
    let python = env_path("CORE3D_LLAMA_PYTHON");
    let gguf = env_path("CORE3D_LLAMA_GGUF");
    let port = free_port();
    let server = Server(
        Command::new(&python)
            .args(["-m", "llama_cpp.server", "--model"])
            .arg(&gguf)
            .args(["--host", "127.0.0.1", "--port", &port.to_string()])
            .args(["--n_ctx", "2048", "--n_threads", "2"])
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .expect("the llama.cpp server starts"),
    );
    let started = Instant::now();
    while !answers(port) {
        assert!(
            started.elapsed() < Duration::from_secs(180),
            "the llama.cpp server did not answer on 127.0.0.1:{port} within 180 s"
        );
        std::thread::sleep(Duration::from_millis(500));
    }

    let dir = tempfile::tempdir().unwrap();
    let queries_dir = dir.path().join("queries");
    std::fs::create_dir(&queries_dir).unwrap();
    let scene = "scene0030_00_annotation.json";
    let all: Vec<serde_json::Value> = serde_json::from_str(
        &std::fs::read_to_string(root().join("tests/data/sr3d-plus/queries").join(scene)).unwrap(),
    )
    .unwrap();
    std::fs::write(
        queries_dir.join(scene),
        serde_json::to_string(&all[..QUERIES]).unwrap(),
    )
    .unwrap();
    let report = dir.path().join("report.json");

    let base_url = format!("llm.base_url=http://127.0.0.1:{port}/v1");
    let timeout = format!("llm.timeout_s={REQUEST_TIMEOUT_S}");
    let run_started = Instant::now();
    let output = Command::new(env!("CARGO_BIN_EXE_core3d"))
        .current_dir(root())
        .args(["eval", "sr3d", "--queries"])
        .arg(&queries_dir)
        .args([
            "--scenes",
            "tests/data/sr3d-plus/scenes",
            "--oracle",
            "--json",
        ])
        .arg(&report)
        .args([
            "--set",
            "parser=llm",
            "--set",
            &base_url,
            "--set",
            "llm.model=gemma",
        ])
        .args(["--set", &timeout])
        .output()
        .unwrap();
    let elapsed = run_started.elapsed().as_secs_f64();
    drop(server);
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(output.status.success(), "eval failed: {stderr}");

    let failures: Vec<&str> = stderr
        .lines()
        .filter(|line| line.contains("LLM parse failed"))
        .collect();
    let fallbacks = failures.len();
    let timeouts = failures
        .iter()
        .filter(|line| line.to_lowercase().contains("time"))
        .count();
    eprintln!(
        "{QUERIES} queries in {elapsed:.1} s ({:.1} s a query); LLM parses kept: {}, fallbacks: \
         {fallbacks}, timeouts: {timeouts}",
        elapsed / QUERIES as f64,
        QUERIES - fallbacks.min(QUERIES)
    );
    assert_eq!(timeouts, 0, "requests hit the client's timeout: {stderr}");
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&report).unwrap()).unwrap();
    let answered = report.pointer("/overall/n").and_then(|n| n.as_u64());
    assert_eq!(answered, Some(QUERIES as u64), "report: {report}");
}
