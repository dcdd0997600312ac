//! `--live`: the Foxglove channels of a run over Foxglove's WebSocket protocol
//! (`foxglove.websocket.v1`), so Foxglove (or any client of that protocol) can watch a run.
//!
//! The server advertises every channel the run will publish before the first message (the
//! tapped edges' types say which), keeps the latest message of each channel and hands it to a
//! new subscriber at once (a viewer that connects late still sees the latest map), and sends
//! each later message to the channel's subscribers as a binary `messageData` frame: opcode
//! 0x01, subscription id (u32 LE), log time (u64 LE ns), payload.
//!
//! The WebSocket itself (the handshake with its accept key and subprotocol, framing, masking,
//! ping/pong, close) is the `tungstenite` crate's.
//!
//! Threads: each client has one thread that owns its socket. It sends the frames the
//! recorder's thread queues for it (a bounded queue per client) and, between them, reads and
//! answers the client's requests without waiting for them.

use crate::foxglove::FoxgloveSchema;
use crate::recorder::Observer;
use base64::Engine;
use serde_json::{json, Value};
use std::collections::HashMap;
use std::net::{SocketAddr, TcpListener, TcpStream};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{sync_channel, Receiver, RecvTimeoutError, SyncSender, TrySendError};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};
use tungstenite::handshake::server::{ErrorResponse, Request, Response};
use tungstenite::http::header::SEC_WEBSOCKET_PROTOCOL;
use tungstenite::http::HeaderValue;
use tungstenite::protocol::WebSocketConfig;
use tungstenite::{Bytes, HandshakeError, Message, Utf8Bytes, WebSocket};

#[cfg(test)]
mod tests;

pub const SUBPROTOCOL: &str = "foxglove.websocket.v1";

/// The largest frame and message a client may send: a viewer only sends small JSON requests,
/// and a client that sends more is dropped.
const READ_LIMIT: usize = 1 << 20;
/// Frames queued for one client, at most. When a client's queue is full the recorder's thread
/// waits for the client's thread to send (as it waited on the socket when it wrote to clients
/// itself): a slow viewer slows the run down rather than missing frames, and a client that is
/// gone (its thread has ended) is skipped at once. A viewer that takes nothing for
/// `STALLED_VIEWER` is stalled: it gets nothing more, so it cannot hang the run.
const QUEUE: usize = 8;
/// How long the recorder waits on a full client queue before it gives that viewer up.
const STALLED_VIEWER: Duration = Duration::from_secs(10);
/// How long a client's thread waits for a queued frame before it looks for requests again, and
/// how often a handshake in progress looks whether the server stopped.
const POLL: Duration = Duration::from_millis(10);
/// How long a client's thread waits for the client's reply to its close frame.
const CLOSE_REPLY_WAIT: Duration = Duration::from_secs(1);
/// How long dropping the server waits for the clients' threads to send what is queued and
/// close; a client not done by then is cut off.
const STOP_WAIT: Duration = Duration::from_secs(5);

struct Channel {
    id: u32,
    topic: String,
    schema: FoxgloveSchema,
    latest: Option<(u64, Vec<u8>)>,
}

/// Frames for one client's thread to send, in order. Dropping every sender asks the thread to
/// send what is queued, then close.
#[derive(Clone)]
struct Outbox {
    queue: SyncSender<Message>,
    /// Set once the viewer took nothing for `stall_limit`: it is sent nothing more.
    stalled: Arc<AtomicBool>,
    /// `STALLED_VIEWER`, shorter in tests.
    stall_limit: Duration,
}

impl Outbox {
    /// Queues `message`, waiting while the queue is full, for `stall_limit` at most.
    fn deliver(&self, message: Message) {
        if self.stalled.load(Ordering::Relaxed) {
            return;
        }
        let deadline = Instant::now() + self.stall_limit;
        let mut message = message;
        loop {
            match self.queue.try_send(message) {
                Ok(()) | Err(TrySendError::Disconnected(_)) => return,
                Err(TrySendError::Full(back)) if Instant::now() < deadline => {
                    message = back;
                    std::thread::sleep(Duration::from_millis(2));
                }
                Err(TrySendError::Full(_)) => {
                    tracing::warn!(
                        "a live viewer took nothing for {:?}; it is sent nothing more",
                        self.stall_limit
                    );
                    self.stalled.store(true, Ordering::Relaxed);
                    return;
                }
            }
        }
    }
}

struct Client {
    id: u64,
    outgoing: Outbox,
    /// A handle of the client's socket, to cut the client off when it does not close in time.
    socket: TcpStream,
    /// Subscription id -> channel id.
    subscriptions: HashMap<u32, u32>,
}

#[derive(Default)]
struct State {
    /// How long a full client queue is waited on (`STALLED_VIEWER`; zero: not set yet).
    stall_limit: Option<Duration>,
    channels: Vec<Channel>,
    clients: Vec<Client>,
    next_client: u64,
    /// Client threads past their handshake that have not ended yet.
    serving: usize,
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
                "schema": engine.encode(c.schema.descriptor_set()),
                "schemaEncoding": "protobuf",
            })
        })
        .collect();
    json!({"op": "advertise", "channels": list}).to_string()
}

fn message_data(subscription: u32, time_ns: u64, payload: &[u8]) -> Message {
    let mut body = Vec::with_capacity(13 + payload.len());
    body.push(0x01);
    body.extend_from_slice(&subscription.to_le_bytes());
    body.extend_from_slice(&time_ns.to_le_bytes());
    body.extend_from_slice(payload);
    Message::Binary(Bytes::from(body))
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

    /// Viewers that connect from now on are given up after `limit` of a full queue.
    #[cfg(test)]
    fn set_stall_limit(&self, limit: Duration) {
        lock(&self.state).stall_limit = Some(limit);
    }

    /// Waits until a viewer has connected (finished its WebSocket handshake) or `timeout` has
    /// passed; whether one did.
    pub fn wait_for_viewer(&self, timeout: Duration) -> bool {
        let deadline = Instant::now() + timeout;
        loop {
            if !lock(&self.state).clients.is_empty() {
                return true;
            }
            if Instant::now() >= deadline {
                return false;
            }
            std::thread::sleep(Duration::from_millis(10));
        }
    }

    /// The id of `topic`'s channel; a new channel is advertised to the connected clients.
    fn channel_id(&self, topic: &str, schema: FoxgloveSchema) -> u32 {
        let (id, advertised, clients) = {
            let mut state = lock(&self.state);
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
            // The clients of now: one that connects later has the channel in its first
            // advertisement.
            let clients: Vec<Outbox> = state.clients.iter().map(|c| c.outgoing.clone()).collect();
            (id, Utf8Bytes::from(text), clients)
        };
        // Outside the lock: a client's thread takes it to answer requests, and a full queue
        // waits for that thread. A client that is gone is removed by its thread.
        for client in clients {
            client.deliver(Message::Text(advertised.clone()));
        }
        id
    }
}

impl Observer for LiveServer {
    fn plan(&mut self, topic: &str, schema: FoxgloveSchema) {
        self.channel_id(topic, schema);
    }

    fn foxglove(&mut self, topic: &str, schema: FoxgloveSchema, time_ns: u64, data: &[u8]) {
        let id = self.channel_id(topic, schema);
        let subscribers: Vec<(Outbox, u32)> = {
            let mut state = lock(&self.state);
            if let Some(channel) = state.channels.iter_mut().find(|c| c.id == id) {
                channel.latest = Some((time_ns, data.to_vec()));
            }
            // Taken under the same lock as `latest`: a client that subscribes later gets this
            // message as the latest, one that subscribed before gets it here, none gets it
            // twice.
            state
                .clients
                .iter()
                .flat_map(|client| {
                    client
                        .subscriptions
                        .iter()
                        .filter(|(_, channel)| **channel == id)
                        .map(|(&subscription, _)| (client.outgoing.clone(), subscription))
                })
                .collect()
        };
        for (client, subscription) in subscribers {
            client.deliver(message_data(subscription, time_ns, data));
        }
    }
}

impl Drop for LiveServer {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::SeqCst);
        // Dropping the clients' queues asks their threads to send what is queued and close.
        let clients = std::mem::take(&mut lock(&self.state).clients);
        let sockets: Vec<TcpStream> = clients.into_iter().map(|c| c.socket).collect();
        let deadline = Instant::now() + STOP_WAIT;
        while lock(&self.state).serving > 0 && Instant::now() < deadline {
            std::thread::sleep(Duration::from_millis(5));
        }
        for socket in sockets {
            let _ = socket.shutdown(std::net::Shutdown::Both);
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

/// Agrees on the Foxglove subprotocol when the client offers it; a client that does not is
/// answered without one (and may go on or give up).
fn agree_on_subprotocol(request: &Request, response: Response) -> Result<Response, ErrorResponse> {
    let offered = request
        .headers()
        .get_all(SEC_WEBSOCKET_PROTOCOL)
        .iter()
        .filter_map(|value| value.to_str().ok())
        .flat_map(|value| value.split(','))
        .any(|protocol| protocol.trim() == SUBPROTOCOL);
    let mut response = response;
    if offered {
        response.headers_mut().insert(
            SEC_WEBSOCKET_PROTOCOL,
            HeaderValue::from_static(SUBPROTOCOL),
        );
    }
    Ok(response)
}

/// The server side of the opening handshake; it gives up when the server stops.
fn handshake(stream: TcpStream, stop: &AtomicBool) -> Result<WebSocket<TcpStream>, String> {
    // Reads time out so that a client that never finishes its request is left when the
    // server stops.
    stream
        .set_read_timeout(Some(POLL))
        .map_err(|e| e.to_string())?;
    let config = WebSocketConfig::default()
        .max_message_size(Some(READ_LIMIT))
        .max_frame_size(Some(READ_LIMIT));
    let mut attempt =
        tungstenite::accept_hdr_with_config(stream, agree_on_subprotocol, Some(config));
    loop {
        match attempt {
            Ok(websocket) => {
                websocket
                    .get_ref()
                    .set_read_timeout(None)
                    .map_err(|e| e.to_string())?;
                return Ok(websocket);
            }
            Err(HandshakeError::Interrupted(_)) if stop.load(Ordering::SeqCst) => {
                return Err("the server stopped during the handshake".into());
            }
            Err(HandshakeError::Interrupted(midway)) => attempt = midway.handshake(),
            Err(HandshakeError::Failure(error)) => return Err(error.to_string()),
        }
    }
}

/// A registered client; ending its thread removes it.
struct Registered<'a> {
    state: &'a Mutex<State>,
    id: u64,
}

impl Drop for Registered<'_> {
    fn drop(&mut self) {
        let mut state = lock(self.state);
        state.clients.retain(|c| c.id != self.id);
        state.serving -= 1;
    }
}

fn serve(stream: TcpStream, state: &Mutex<State>, stop: &AtomicBool) -> Result<(), String> {
    stream.set_nonblocking(false).map_err(|e| e.to_string())?;
    let mut websocket = handshake(stream, stop)?;
    let socket = websocket.get_ref().try_clone().map_err(|e| e.to_string())?;
    // Bounded by QUEUE frames; see there for what a full queue does.
    let (outgoing, queue) = sync_channel(QUEUE);
    let (registered, greeting) = {
        let mut shared = lock(state);
        if stop.load(Ordering::SeqCst) {
            return Ok(());
        }
        let info = json!({
            "op": "serverInfo",
            "name": "core3d",
            "capabilities": [],
            "supportedEncodings": [],
            "metadata": {},
            "sessionId": std::process::id().to_string(),
        });
        let channels: Vec<&Channel> = shared.channels.iter().collect();
        // Taken under the same lock as the registration: every channel is in this
        // advertisement or advertised through the queue, none in both.
        let greeting = [info.to_string(), advertisement(&channels)];
        let stall_limit = shared.stall_limit.unwrap_or(STALLED_VIEWER);
        shared.next_client += 1;
        shared.serving += 1;
        let id = shared.next_client;
        shared.clients.push(Client {
            id,
            outgoing: Outbox {
                queue: outgoing,
                stalled: Arc::new(AtomicBool::new(false)),
                stall_limit,
            },
            socket,
            subscriptions: HashMap::new(),
        });
        (Registered { state, id }, greeting)
    };
    for text in greeting {
        websocket
            .write(Message::text(text))
            .map_err(|e| e.to_string())?;
    }
    websocket.flush().map_err(|e| e.to_string())?;
    converse(&mut websocket, &registered, &queue).map_err(|e| e.to_string())
}

/// Sends the client's queued frames and answers its requests until it closes, fails, or the
/// server stops.
fn converse(
    websocket: &mut WebSocket<TcpStream>,
    client: &Registered,
    queue: &Receiver<Message>,
) -> tungstenite::Result<()> {
    loop {
        match queue.recv_timeout(POLL) {
            Ok(message) => {
                websocket.write(message)?;
                // What else is queued (a queue's worth at most, so requests are not starved),
                // then one flush.
                for message in queue.try_iter().take(QUEUE) {
                    websocket.write(message)?;
                }
                websocket.flush()?;
            }
            Err(RecvTimeoutError::Timeout) => {}
            Err(RecvTimeoutError::Disconnected) => return close(websocket),
        }
        for _ in 0..QUEUE {
            let Some(message) = read_now(websocket)? else {
                break;
            };
            match message {
                Message::Text(text) => {
                    let request: Value = serde_json::from_str(&text).unwrap_or(Value::Null);
                    let replies = {
                        let mut state = lock(client.state);
                        let state = &mut *state;
                        match state.clients.iter_mut().find(|c| c.id == client.id) {
                            Some(entry) => handle_request(&request, entry, &state.channels),
                            None => Vec::new(),
                        }
                    };
                    for reply in replies {
                        websocket.write(reply)?;
                    }
                }
                Message::Close(_) => {
                    // tungstenite has queued the reply; sending it ends the connection.
                    return match websocket.flush() {
                        Err(tungstenite::Error::ConnectionClosed) => Ok(()),
                        other => other,
                    };
                }
                // tungstenite has queued the pong to a ping; the flush below sends it.
                _ => {}
            }
        }
        websocket.flush()?;
    }
}

/// The client's next message if one has arrived, without waiting for one.
fn read_now(websocket: &mut WebSocket<TcpStream>) -> tungstenite::Result<Option<Message>> {
    websocket.get_ref().set_nonblocking(true)?;
    let read = websocket.read();
    // Writes block again (the back-pressure of a slow client).
    websocket.get_ref().set_nonblocking(false)?;
    match read {
        Ok(message) => Ok(Some(message)),
        Err(tungstenite::Error::Io(error)) if error.kind() == std::io::ErrorKind::WouldBlock => {
            Ok(None)
        }
        Err(error) => Err(error),
    }
}

/// Closes the connection when the server stops: the close frame, then (for a while) the
/// client's reply, so the connection ends cleanly after everything sent was read.
fn close(websocket: &mut WebSocket<TcpStream>) -> tungstenite::Result<()> {
    websocket.close(None)?;
    websocket
        .get_ref()
        .set_read_timeout(Some(CLOSE_REPLY_WAIT))?;
    loop {
        match websocket.read() {
            Ok(_) => {}
            Err(tungstenite::Error::ConnectionClosed) => return Ok(()),
            Err(error) => return Err(error),
        }
    }
}

/// Applies a client's request; the frames to send it at once.
fn handle_request(request: &Value, client: &mut Client, channels: &[Channel]) -> Vec<Message> {
    let entries = |key: &str| request[key].as_array().cloned().unwrap_or_default();
    let mut replies = Vec::new();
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
                    replies.push(message_data(subscription, *time, data));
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
    replies
}
