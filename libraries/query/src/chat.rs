//! A client for OpenAI-compatible chat-completion endpoints (llama.cpp server, vLLM, Ollama,
//! hosted APIs): one user message of text and optional images, the reply's text back.

use serde::{Deserialize, Serialize};
use serde_json::{json, Value};
use std::time::Duration;

/// Where and how to reach a chat model.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ChatConfig {
    /// Endpoint root, e.g. `http://127.0.0.1:8080/v1`; `/chat/completions` is appended.
    pub base_url: String,
    pub model: String,
    /// Name of the environment variable holding the API key (sent as a bearer token).
    pub api_key_env: String,
    /// Seconds before a request is abandoned (0: 60).
    pub timeout_s: f64,
    /// The most tokens each kind of reply may take. Without a cap a small model generates
    /// until its context is full, and a single-slot server stays busy past the timeout.
    pub max_tokens: MaxTokens,
    /// Sent as `seed` (with `temperature: 0`) so that servers that sample anyway repeat
    /// themselves; `null` sends none, for servers that reject the field.
    pub seed: Option<u64>,
}

impl Default for ChatConfig {
    fn default() -> Self {
        Self {
            base_url: String::new(),
            model: String::new(),
            api_key_env: String::new(),
            timeout_s: 0.0,
            max_tokens: MaxTokens::default(),
            seed: Some(0),
        }
    }
}

/// Which reply a request asks for, and so its token budget.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ReplyKind {
    /// The query parse: four short lines.
    Parse,
    /// One index among the candidates (selection, viewpoint choice).
    Index,
    /// Yes or no (the red-box check).
    YesNo,
}

/// Token budgets per reply kind, fitted to the replies with room for a little chatter.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct MaxTokens {
    pub parse: u32,
    pub index: u32,
    pub yes_no: u32,
}

impl Default for MaxTokens {
    fn default() -> Self {
        Self {
            parse: 96,
            index: 8,
            yes_no: 4,
        }
    }
}

impl MaxTokens {
    /// Each budget with its param name, for the checks that walk them: kept beside `of`, so
    /// that a new kind of reply is added to both.
    pub fn named(&self) -> [(&'static str, u32); 3] {
        [
            ("parse", self.of(ReplyKind::Parse)),
            ("index", self.of(ReplyKind::Index)),
            ("yes_no", self.of(ReplyKind::YesNo)),
        ]
    }

    pub fn of(&self, kind: ReplyKind) -> u32 {
        match kind {
            ReplyKind::Parse => self.parse,
            ReplyKind::Index => self.index,
            ReplyKind::YesNo => self.yes_no,
        }
    }
}

/// Why a chat request produced no usable reply.
#[derive(Debug, thiserror::Error)]
pub enum ChatError {
    #[error("cannot reach {url}: {message}")]
    Transport { url: String, message: String },
    #[error("{url} answered HTTP {status}: {body}")]
    Status {
        url: String,
        status: u16,
        body: String,
    },
    #[error("{url} sent a reply that is not a chat completion: {message}")]
    Malformed { url: String, message: String },
    #[error("https endpoints need core3d built with `--features https` ({url})")]
    NoTls { url: String },
}

pub struct ChatClient {
    config: ChatConfig,
    agent: ureq::Agent,
}

/// A PNG image for a chat message.
pub struct ImagePart {
    pub png: Vec<u8>,
}

impl ChatClient {
    pub fn new(config: ChatConfig) -> Self {
        let timeout = if config.timeout_s > 0.0 {
            config.timeout_s
        } else {
            60.0
        };
        let agent = ureq::Agent::config_builder()
            .timeout_global(Some(Duration::from_secs_f64(timeout)))
            .http_status_as_error(false)
            .build()
            .into();
        Self { config, agent }
    }

    pub fn config(&self) -> &ChatConfig {
        &self.config
    }

    fn url(&self) -> String {
        format!(
            "{}/chat/completions",
            self.config.base_url.trim_end_matches('/')
        )
    }

    /// The request body: one user message, `temperature: 0`, the budget of `kind`, the seed.
    pub fn request_body(&self, text: &str, images: &[ImagePart], kind: ReplyKind) -> Value {
        let content = if images.is_empty() {
            json!(text)
        } else {
            let mut parts = vec![json!({"type": "text", "text": text})];
            for image in images {
                parts.push(json!({
                    "type": "image_url",
                    "image_url": {"url": format!("data:image/png;base64,{}", base64(&image.png))}
                }));
            }
            Value::Array(parts)
        };
        let mut body = json!({
            "model": self.config.model,
            "messages": [{"role": "user", "content": content}],
            "temperature": 0,
            "max_tokens": self.config.max_tokens.of(kind),
        });
        if let Some(seed) = self.config.seed {
            body["seed"] = json!(seed);
        }
        body
    }

    /// Sends `text` (and `images`, as PNG data URLs) and returns the reply's content.
    pub fn ask(
        &self,
        text: &str,
        images: &[ImagePart],
        kind: ReplyKind,
    ) -> Result<String, ChatError> {
        let url = self.url();
        if url.starts_with("https://") && !cfg!(feature = "https") {
            return Err(ChatError::NoTls { url });
        }
        let body = self.request_body(text, images, kind);
        let mut request = self
            .agent
            .post(&url)
            .header("Content-Type", "application/json");
        if !self.config.api_key_env.is_empty() {
            if let Ok(key) = std::env::var(&self.config.api_key_env) {
                request = request.header("Authorization", format!("Bearer {key}"));
            }
        }
        let mut response = request
            .send(body.to_string())
            .map_err(|e| ChatError::Transport {
                url: url.clone(),
                message: e.to_string(),
            })?;
        let status = response.status().as_u16();
        let text = response
            .body_mut()
            .read_to_string()
            .map_err(|e| ChatError::Transport {
                url: url.clone(),
                message: e.to_string(),
            })?;
        if !(200..300).contains(&status) {
            let body: String = text.chars().take(200).collect();
            return Err(ChatError::Status { url, status, body });
        }
        let reply: Value = serde_json::from_str(&text).map_err(|e| ChatError::Malformed {
            url: url.clone(),
            message: e.to_string(),
        })?;
        reply["choices"][0]["message"]["content"]
            .as_str()
            .map(str::to_string)
            .ok_or(ChatError::Malformed {
                url,
                message: "no choices[0].message.content".into(),
            })
    }
}

/// Standard base64 with padding (the encoding of `data:` URLs).
pub fn base64(bytes: &[u8]) -> String {
    use base64::Engine;
    base64::engine::general_purpose::STANDARD.encode(bytes)
}

#[cfg(test)]
mod tests {
    #[test]
    fn base64_of_known_strings() {
        assert_eq!(super::base64(b""), "");
        assert_eq!(super::base64(b"f"), "Zg==");
        assert_eq!(super::base64(b"fo"), "Zm8=");
        assert_eq!(super::base64(b"foo"), "Zm9v");
        assert_eq!(super::base64(b"foobar"), "Zm9vYmFy");
    }
}
