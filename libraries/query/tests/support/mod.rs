//! A real HTTP server on 127.0.0.1 that answers like an OpenAI-compatible chat endpoint with
//! canned replies, and records every request body. Bounded: it serves the given replies and
//! stops.
#![allow(dead_code)]

use std::io::{BufRead, BufReader, Read, Write};
use std::net::TcpListener;
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::Duration;

/// What the stub does for one request.
#[derive(Clone, Debug)]
pub enum Reply {
    /// A chat completion whose content is this text.
    Content(String),
    /// An HTTP error status with a body.
    Status(u16, String),
    /// A 200 reply whose body is not a chat completion.
    Garbage(String),
    /// Wait this long before answering (to exceed the client's timeout).
    Delay(Duration, String),
}

pub struct StubServer {
    pub base_url: String,
    pub requests: Arc<Mutex<Vec<serde_json::Value>>>,
    thread: Option<JoinHandle<()>>,
}

impl StubServer {
    /// Serves `replies` in order, one per connection, then stops.
    pub fn start(replies: Vec<Reply>) -> Self {
        let listener = TcpListener::bind("127.0.0.1:0").unwrap();
        let address = listener.local_addr().unwrap();
        let requests = Arc::new(Mutex::new(Vec::new()));
        let recorded = requests.clone();
        let thread = std::thread::spawn(move || {
            for reply in replies {
                let Ok((stream, _)) = listener.accept() else {
                    return;
                };
                stream.set_read_timeout(Some(Duration::from_secs(10))).ok();
                let mut reader = BufReader::new(stream);
                let mut length = 0usize;
                loop {
                    let mut line = String::new();
                    if reader.read_line(&mut line).unwrap_or(0) == 0 {
                        break;
                    }
                    let lower = line.to_ascii_lowercase();
                    if let Some(value) = lower.strip_prefix("content-length:") {
                        length = value.trim().parse().unwrap_or(0);
                    }
                    if line == "\r\n" {
                        break;
                    }
                }
                let mut body = vec![0u8; length];
                if reader.read_exact(&mut body).is_err() {
                    continue;
                }
                recorded
                    .lock()
                    .unwrap()
                    .push(serde_json::from_slice(&body).unwrap_or(serde_json::Value::Null));
                let (status, text) = match reply {
                    Reply::Content(content) => (200, completion(&content)),
                    Reply::Status(status, body) => (status, body),
                    Reply::Garbage(body) => (200, body),
                    Reply::Delay(delay, content) => {
                        std::thread::sleep(delay);
                        (200, completion(&content))
                    }
                };
                let mut stream = reader.into_inner();
                let _ = write!(
                    stream,
                    "HTTP/1.1 {status} X\r\nContent-Type: application/json\r\nContent-Length: {}\r\nConnection: close\r\n\r\n{text}",
                    text.len()
                );
                let _ = stream.flush();
            }
        });
        Self {
            base_url: format!("http://{address}/v1"),
            requests,
            thread: Some(thread),
        }
    }

    /// The text of the user message of request `index`.
    pub fn prompt(&self, index: usize) -> String {
        let requests = self.requests.lock().unwrap();
        let content = &requests[index]["messages"][0]["content"];
        match content {
            serde_json::Value::String(text) => text.clone(),
            serde_json::Value::Array(parts) => parts
                .iter()
                .filter_map(|p| p["text"].as_str())
                .collect::<Vec<_>>()
                .join("\n"),
            _ => String::new(),
        }
    }

    /// Whether request `index` carried a PNG data URL.
    pub fn has_image(&self, index: usize) -> bool {
        let requests = self.requests.lock().unwrap();
        requests[index]["messages"][0]["content"]
            .as_array()
            .is_some_and(|parts| {
                parts.iter().any(|p| {
                    p["image_url"]["url"]
                        .as_str()
                        .is_some_and(|u| u.starts_with("data:image/png;base64,iVBOR"))
                })
            })
    }

    pub fn request_count(&self) -> usize {
        self.requests.lock().unwrap().len()
    }
}

impl Drop for StubServer {
    fn drop(&mut self) {
        // The thread ends after its last reply; a test that sent fewer requests leaves it
        // blocked in accept, which ends with the test process.
        if let Some(thread) = self.thread.take() {
            if thread.is_finished() {
                let _ = thread.join();
            }
        }
    }
}

fn completion(content: &str) -> String {
    serde_json::json!({
        "id": "stub",
        "object": "chat.completion",
        "choices": [{"index": 0, "message": {"role": "assistant", "content": content}, "finish_reason": "stop"}]
    })
    .to_string()
}
