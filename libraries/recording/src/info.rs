//! `core3d mcap info`: channels, schemas, message counts and time range of a recording, read
//! linearly so that a truncated file reports what is readable instead of failing.

use crate::error::RecordingError;
use crate::reader;
use serde::Serialize;
use std::collections::BTreeMap;
use std::fmt::Write;
use std::path::Path;

#[derive(Clone, Debug, Default, Serialize)]
pub struct ChannelInfo {
    pub id: u16,
    pub topic: String,
    pub schema: String,
    pub schema_encoding: String,
    pub message_encoding: String,
    pub messages: u64,
    pub first_ns: u64,
    pub last_ns: u64,
}

#[derive(Clone, Debug, Serialize)]
pub struct RecordingInfo {
    pub path: String,
    /// False when the file ends early or is damaged; the counts are what could be read.
    pub complete: bool,
    /// What stopped the read, when `complete` is false.
    pub problem: Option<String>,
    pub messages: u64,
    pub start_ns: Option<u64>,
    pub end_ns: Option<u64>,
    pub channels: Vec<ChannelInfo>,
    /// Schema name -> encoding.
    pub schemas: BTreeMap<String, String>,
}

/// Reads the whole file; only a file that cannot be opened is an error.
pub fn info(path: &Path) -> Result<RecordingInfo, RecordingError> {
    let mut channels: BTreeMap<u16, ChannelInfo> = BTreeMap::new();
    let mut schemas = BTreeMap::new();
    let mut problem = None;
    for message in reader::messages(path)? {
        let message = match message {
            Ok(message) => message,
            Err(error) => {
                problem = Some(match error {
                    RecordingError::Content { message, .. } => message,
                    other => other.to_string(),
                });
                break;
            }
        };
        let channel = channels.entry(message.channel.id).or_insert_with(|| {
            let (schema, encoding) = message
                .channel
                .schema
                .as_ref()
                .map(|s| (s.name.clone(), s.encoding.clone()))
                .unwrap_or_default();
            if !schema.is_empty() {
                schemas.insert(schema.clone(), encoding.clone());
            }
            ChannelInfo {
                id: message.channel.id,
                topic: message.channel.topic.clone(),
                schema,
                schema_encoding: encoding,
                message_encoding: message.channel.message_encoding.clone(),
                messages: 0,
                first_ns: message.log_time,
                last_ns: message.log_time,
            }
        });
        channel.messages += 1;
        channel.first_ns = channel.first_ns.min(message.log_time);
        channel.last_ns = channel.last_ns.max(message.log_time);
    }
    let channels: Vec<ChannelInfo> = channels.into_values().collect();
    Ok(RecordingInfo {
        path: path.display().to_string(),
        complete: problem.is_none(),
        problem,
        messages: channels.iter().map(|c| c.messages).sum(),
        start_ns: channels.iter().map(|c| c.first_ns).min(),
        end_ns: channels.iter().map(|c| c.last_ns).max(),
        channels,
        schemas,
    })
}

fn seconds(ns: u64) -> String {
    format!("{:.3} s", ns as f64 / 1e9)
}

/// The report as text.
pub fn format_info(info: &RecordingInfo) -> String {
    let mut text = String::new();
    let _ = writeln!(text, "file:      {}", info.path);
    if let Some(problem) = &info.problem {
        let _ = writeln!(text, "warning:   {problem}; showing what is readable");
    }
    let _ = writeln!(text, "messages:  {}", info.messages);
    if let (Some(start), Some(end)) = (info.start_ns, info.end_ns) {
        let _ = writeln!(
            text,
            "time:      {} .. {} ({})",
            seconds(start),
            seconds(end),
            seconds(end - start)
        );
    }
    let _ = writeln!(text, "schemas:   {}", info.schemas.len());
    for (name, encoding) in &info.schemas {
        let _ = writeln!(text, "  {name} ({encoding})");
    }
    let _ = writeln!(text, "channels:  {}", info.channels.len());
    let width = info
        .channels
        .iter()
        .map(|c| c.topic.len())
        .max()
        .unwrap_or(0);
    for channel in &info.channels {
        let _ = writeln!(
            text,
            "  {:width$}  {:>6} msgs  {} [{}]",
            channel.topic, channel.messages, channel.schema, channel.message_encoding
        );
    }
    text
}
