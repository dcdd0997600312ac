//! `--live`: the Foxglove channels of a run over Foxglove's WebSocket protocol
//! (`foxglove.websocket.v1`), so Foxglove (or any client of that protocol) can watch a run.
//!
//! The server advertises every channel the run will publish before the first message (the
//! tapped edges' types say which), keeps the latest message of each channel and hands it to a
//! new subscriber at once (a viewer that connects late still sees the latest map), and sends
//! each later message to the channel's subscribers as a binary `messageData` frame: opcode
//! 0x01, subscription id (u32 LE), log time (u64 LE ns), payload.

mod sha1;
pub mod websocket;

use crate::foxglove::FoxgloveSchema;
use crate::session::Observer;
use base64::Engine;
use serde_json::{json, Value};
use std::collections::HashMap;
use std::io::Write;
use std::net::{SocketAddr, TcpListener, TcpStream};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Duration;
use websocket::{OP_BINARY, OP_CLOSE, OP_PING, OP_PONG, OP_TEXT};

pub const SUBPROTOCOL: &str = "foxglove.websocket.v1";

struct Channel {
    id: u32,
    topic: String,
    schema: FoxgloveSchema,
    latest: Option<(u64, Vec<u8>)>,
}

struct Client {
    id: u64,
    stream: TcpStream,
    /// Subscription id -> channel id.
    subscriptions: HashMap<u32, u32>,
}

#[derive(Default)]
struct State {
    channels: Vec<Channel>,
    clients: Vec<Client>,
    next_client: u64,
}

/// The live view's server; it stops when dropped.
pub struct LiveServer {
    address: SocketAddr,
    state: Arc<Mutex<State>>,
    stop: Arc<AtomicBool>,
}

fn advertisement(channels: &[&Channel]) -> String {
    let engine = base64::engine::general_purpose::STANDARD;
    let list: Vec<Value> = channels
        .iter()
        .map(|c| {
            json!({
                "id": c.id,
                "topic": c.topic,
                "encoding": "protobuf",
                "schemaName": c.schema.name,
                "schema": engine.encode(c.schema.descriptor_set),
                "schemaEncoding": "protobuf",
            })
        })
        .collect();
    json!({"op": "advertise", "channels": list}).to_string()
}

fn message_data(subscription: u32, time_ns: u64, payload: &[u8]) -> Vec<u8> {
    let mut body = Vec::with_capacity(13 + payload.len());
    body.push(0x01);
    body.extend_from_slice(&subscription.to_le_bytes());
    body.extend_from_slice(&time_ns.to_le_bytes());
    body.extend_from_slice(payload);
    websocket::frame(OP_BINARY, &body)
}

fn lock(state: &Mutex<State>) -> std::sync::MutexGuard<'_, State> {
    state.lock().unwrap_or_else(|p| p.into_inner())
}

impl LiveServer {
    /// Binds `address` (127.0.0.1 unless the user says otherwise) and starts accepting.
    pub fn start(address: &str) -> std::io::Result<Self> {
        let listener = TcpListener::bind(address)?;
        let address = listener.local_addr()?;
        listener.set_nonblocking(true)?;
        let state = Arc::new(Mutex::new(State::default()));
        let stop = Arc::new(AtomicBool::new(false));
        let (accept_state, accept_stop) = (state.clone(), stop.clone());
        std::thread::Builder::new()
            .name("core3d-live-accept".into())
            .spawn(move || accept_loop(listener, accept_state, accept_stop))?;
        tracing::info!("live view on ws://{address} ({SUBPROTOCOL})");
        Ok(Self {
            address,
            state,
            stop,
        })
    }

    pub fn address(&self) -> SocketAddr {
        self.address
    }

    /// Waits until a viewer has connected (finished its WebSocket handshake) or `timeout` has
    /// passed; whether one did.
    pub fn wait_for_viewer(&self, timeout: Duration) -> bool {
        let deadline = std::time::Instant::now() + timeout;
        loop {
            if !lock(&self.state).clients.is_empty() {
                return true;
            }
            if std::time::Instant::now() >= deadline {
                return false;
            }
            std::thread::sleep(Duration::from_millis(10));
        }
    }

    fn channel_id(state: &mut State, topic: &str, schema: FoxgloveSchema) -> u32 {
        if let Some(channel) = state.channels.iter().find(|c| c.topic == topic) {
            return channel.id;
        }
        let id = state.channels.len() as u32 + 1;
        state.channels.push(Channel {
            id,
            topic: topic.to_string(),
            schema,
            latest: None,
        });
        let text = advertisement(&[state.channels.last().expect("just pushed")]);
        let frame = websocket::frame(OP_TEXT, text.as_bytes());
        state
            .clients
            .retain_mut(|client| client.stream.write_all(&frame).is_ok());
        id
    }
}

impl Observer for LiveServer {
    fn plan(&mut self, topic: &str, schema: FoxgloveSchema) {
        Self::channel_id(&mut lock(&self.state), topic, schema);
    }

    fn foxglove(&mut self, topic: &str, schema: FoxgloveSchema, time_ns: u64, data: &[u8]) {
        let mut state = lock(&self.state);
        let id = Self::channel_id(&mut state, topic, schema);
        let state = &mut *state;
        for client in &mut state.clients {
            for (&subscription, _) in client.subscriptions.iter().filter(|(_, c)| **c == id) {
                let _ = client
                    .stream
                    .write_all(&message_data(subscription, time_ns, data));
            }
        }
        if let Some(channel) = state.channels.iter_mut().find(|c| c.id == id) {
            channel.latest = Some((time_ns, data.to_vec()));
        }
    }
}

impl Drop for LiveServer {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::SeqCst);
        for client in &lock(&self.state).clients {
            let _ = (&client.stream).write_all(&websocket::frame(OP_CLOSE, &[]));
            let _ = client.stream.shutdown(std::net::Shutdown::Both);
        }
    }
}

fn accept_loop(listener: TcpListener, state: Arc<Mutex<State>>, stop: Arc<AtomicBool>) {
    while !stop.load(Ordering::SeqCst) {
        match listener.accept() {
            Ok((stream, peer)) => {
                let state = state.clone();
                let stop = stop.clone();
                let _ = std::thread::Builder::new()
                    .name("core3d-live-client".into())
                    .spawn(move || {
                        if let Err(error) = serve(stream, &state, &stop) {
                            tracing::debug!("live view client {peer}: {error}");
                        }
                    });
            }
            Err(error) if error.kind() == std::io::ErrorKind::WouldBlock => {
                std::thread::sleep(Duration::from_millis(20));
            }
            Err(error) => {
                tracing::warn!("live view: {error}");
                return;
            }
        }
    }
}

fn serve(stream: TcpStream, state: &Mutex<State>, stop: &AtomicBool) -> Result<(), String> {
    stream.set_nonblocking(false).map_err(|e| e.to_string())?;
    websocket::handshake(&stream, SUBPROTOCOL)?;
    let id = {
        let mut state = lock(state);
        let mut writer = stream.try_clone().map_err(|e| e.to_string())?;
        let info = json!({
            "op": "serverInfo",
            "name": "core3d",
            "capabilities": [],
            "supportedEncodings": [],
            "metadata": {},
            "sessionId": std::process::id().to_string(),
        });
        let channels: Vec<&Channel> = state.channels.iter().collect();
        for text in [info.to_string(), advertisement(&channels)] {
            writer
                .write_all(&websocket::frame(OP_TEXT, text.as_bytes()))
                .map_err(|e| e.to_string())?;
        }
        state.next_client += 1;
        let id = state.next_client;
        state.clients.push(Client {
            id,
            stream: writer,
            subscriptions: HashMap::new(),
        });
        id
    };
    let mut reader = stream;
    while !stop.load(Ordering::SeqCst) {
        let (opcode, payload) =
            websocket::read_frame(&mut reader, 1 << 20).map_err(|e| e.to_string())?;
        let mut state = lock(state);
        let state = &mut *state;
        let Some(client) = state.clients.iter_mut().find(|c| c.id == id) else {
            break;
        };
        match opcode {
            OP_TEXT => {
                let request: Value = serde_json::from_slice(&payload).unwrap_or(Value::Null);
                handle_request(&request, client, &state.channels);
            }
            OP_PING => {
                let _ = client
                    .stream
                    .write_all(&websocket::frame(OP_PONG, &payload));
            }
            OP_CLOSE => break,
            _ => {}
        }
    }
    lock(state).clients.retain(|c| c.id != id);
    Ok(())
}

fn handle_request(request: &Value, client: &mut Client, channels: &[Channel]) {
    let entries = |key: &str| request[key].as_array().cloned().unwrap_or_default();
    match request["op"].as_str() {
        Some("subscribe") => {
            for entry in entries("subscriptions") {
                let (Some(subscription), Some(channel)) =
                    (entry["id"].as_u64(), entry["channelId"].as_u64())
                else {
                    continue;
                };
                let (subscription, channel) = (subscription as u32, channel as u32);
                client.subscriptions.insert(subscription, channel);
                // The latest message at once, so a late viewer sees the current state.
                if let Some((time, data)) = channels
                    .iter()
                    .find(|c| c.id == channel)
                    .and_then(|c| c.latest.as_ref())
                {
                    let _ = client
                        .stream
                        .write_all(&message_data(subscription, *time, data));
                }
            }
        }
        Some("unsubscribe") => {
            for entry in entries("subscriptionIds") {
                if let Some(subscription) = entry.as_u64() {
                    client.subscriptions.remove(&(subscription as u32));
                }
            }
        }
        _ => {}
    }
}
