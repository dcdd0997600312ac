//! The LLM client against a real OpenAI-compatible server: llama.cpp's Python server with a
//! small packaged model (docs/llm-server.md has the setup). Building llama.cpp takes most of an
//! hour on 2 cores, so CI leaves this out; run it with
//!
//! ```sh
//! CORE3D_LLAMA_PYTHON=~/venv-llama/bin/python CORE3D_LLAMA_GGUF=~/venv-llama/gemma3-270m-q4_k_m.gguf \
//!     cargo test --release --test it llm_server:: -- --ignored --nocapture
//! ```
//!
//! What it proves: every request of `eval sr3d --set parser=llm` ends before the client's
//! timeout (the requests carry `max_tokens`, so a model that ignores the format still stops),
//! and every query gets an answer, from the LLM's parse or from the deterministic fallback.

use crate::common::root;
use core3d_test_support::free_port;
use std::io::{Read, Write};
use std::net::{TcpListener, TcpStream};
use std::path::PathBuf;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

/// Queries taken from the scene: enough to see several requests, few enough for a slow machine.
const QUERIES: usize = 3;
/// The client's per-request timeout in this test (seconds).
const REQUEST_TIMEOUT_S: f64 = 120.0;
/// Reply tokens for the parse in this test. The build that runs on these machines (no native
/// SIMD flags) generates about one token a second on 2 busy cores while it prefills the
/// 255-token prompt in under a second, so the reply length, not the prompt, sets the time:
/// the default 96 tokens took 45-95 s a request. 24 tokens still hold a four-line reply.
const PARSE_TOKENS: u32 = 24;

/// A pass-through proxy on 127.0.0.1 that keeps every request body the client sends.
struct Recorder {
    port: u16,
    bodies: std::sync::Arc<std::sync::Mutex<Vec<String>>>,
}

/// The body of each HTTP request in `bytes` (by Content-Length).
fn request_bodies(bytes: &[u8]) -> Vec<String> {
    let text = String::from_utf8_lossy(bytes);
    let mut bodies = Vec::new();
    let mut rest: &str = &text;
    while let Some(end) = rest.find("\r\n\r\n") {
        let head = &rest[..end];
        let length = head
            .lines()
            .find_map(|l| {
                let (name, value) = l.split_once(':')?;
                name.eq_ignore_ascii_case("content-length")
                    .then(|| value.trim().parse::<usize>().ok())?
            })
            .unwrap_or(0);
        let start = end + 4;
        let stop = (start + length).min(rest.len());
        bodies.push(rest[start..stop].to_string());
        rest = &rest[stop..];
    }
    bodies
}

impl Recorder {
    fn start(upstream: u16) -> Recorder {
        let listener = TcpListener::bind("127.0.0.1:0").expect("a port on 127.0.0.1");
        let port = listener.local_addr().unwrap().port();
        let bodies = std::sync::Arc::new(std::sync::Mutex::new(Vec::new()));
        let kept = bodies.clone();
        std::thread::spawn(move || {
            for client in listener.incoming().flatten() {
                let kept = kept.clone();
                std::thread::spawn(move || {
                    let Ok(server) = TcpStream::connect(("127.0.0.1", upstream)) else {
                        return;
                    };
                    let (mut from_server, mut to_client) =
                        (server.try_clone().unwrap(), client.try_clone().unwrap());
                    let back = std::thread::spawn(move || {
                        let _ = std::io::copy(&mut from_server, &mut to_client);
                        let _ = to_client.shutdown(std::net::Shutdown::Write);
                    });
                    let (mut from_client, mut to_server) = (client, server);
                    let mut seen = Vec::new();
                    let mut buffer = [0u8; 16384];
                    loop {
                        match from_client.read(&mut buffer) {
                            Ok(0) | Err(_) => break,
                            Ok(n) => {
                                seen.extend_from_slice(&buffer[..n]);
                                if to_server.write_all(&buffer[..n]).is_err() {
                                    break;
                                }
                            }
                        }
                    }
                    let _ = to_server.shutdown(std::net::Shutdown::Write);
                    let _ = back.join();
                    kept.lock().unwrap().extend(request_bodies(&seen));
                });
            }
        });
        Recorder { port, bodies }
    }
}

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
            // A bounded context (the prompt and reply need under 300 tokens) and Gemma's own
            // chat template: without it the server wraps the prompt in Llama 2's [INST].
            .args([
                "--n_ctx",
                "1024",
                "--n_threads",
                "2",
                "--chat_format",
                "gemma",
            ])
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

    let recorder = Recorder::start(port);
    let base_url = format!("llm.base_url=http://127.0.0.1:{}/v1", recorder.port);
    let parse_tokens = format!("llm.max_tokens.parse={PARSE_TOKENS}");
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
        .args(["--set", &timeout, "--set", &parse_tokens])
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

    // Every request carried the reply budget, temperature 0 and a seed.
    let bodies = recorder.bodies.lock().unwrap().clone();
    let chats: Vec<serde_json::Value> = bodies
        .iter()
        .filter_map(|b| serde_json::from_str(b).ok())
        .filter(|b: &serde_json::Value| b.get("messages").is_some())
        .collect();
    assert_eq!(chats.len(), QUERIES, "requests: {bodies:?}");
    for chat in &chats {
        assert_eq!(chat["max_tokens"], PARSE_TOKENS, "{chat}");
        assert_eq!(chat["temperature"].as_f64(), Some(0.0), "{chat}");
        assert!(chat["seed"].is_u64(), "{chat}");
    }
    // Every reply was read: parsed, or rejected by the strict reader with its reason (not a
    // transport error).
    for failure in &failures {
        let strict = [
            "expected 4 lines",
            "line 1 ",
            "line 2",
            "line 3:",
            "line 4:",
            "needs two related",
        ];
        assert!(
            strict.iter().any(|reason| failure.contains(reason)),
            "a reply was not read by the strict reader: {failure}"
        );
    }
}
