//! The live view against a real WebSocket client (tungstenite's) and against raw bytes, over
//! 127.0.0.1.

use super::*;
use crate::foxglove::{POINT_CLOUD, SCENE_UPDATE};
use std::io::{Read, Write};
use tungstenite::error::{ProtocolError, SubProtocolError};
use tungstenite::handshake::client::Response as ClientResponse;
use tungstenite::http::Uri;
use tungstenite::ClientRequestBuilder;

/// How long a test waits for anything the server should send.
const WAIT: Duration = Duration::from_secs(10);

type Viewer = WebSocket<TcpStream>;

fn start() -> LiveServer {
    LiveServer::start("127.0.0.1:0").unwrap()
}

fn connect(
    server: &LiveServer,
    subprotocol: Option<&str>,
) -> Result<(Viewer, ClientResponse), tungstenite::Error> {
    let stream = TcpStream::connect(server.address()).unwrap();
    stream.set_read_timeout(Some(WAIT)).unwrap();
    let uri: Uri = format!("ws://{}/", server.address()).parse().unwrap();
    let mut request = ClientRequestBuilder::new(uri);
    if let Some(subprotocol) = subprotocol {
        request = request.with_sub_protocol(subprotocol);
    }
    tungstenite::client(request, stream).map_err(|error| match error {
        HandshakeError::Failure(error) => error,
        HandshakeError::Interrupted(_) => panic!("no handshake response within {WAIT:?}"),
    })
}

fn text(viewer: &mut Viewer) -> Value {
    match viewer.read().unwrap() {
        Message::Text(text) => serde_json::from_str(&text).unwrap(),
        other => panic!("expected a text frame, got {other:?}"),
    }
}

fn binary(viewer: &mut Viewer) -> Vec<u8> {
    match viewer.read().unwrap() {
        Message::Binary(data) => data.to_vec(),
        other => panic!("expected a binary frame, got {other:?}"),
    }
}

fn send(viewer: &mut Viewer, request: Value) {
    viewer.send(Message::text(request.to_string())).unwrap();
}

/// A `messageData` frame as the Foxglove WebSocket protocol lays it out.
fn expected_message_data(subscription: u32, time_ns: u64, payload: &[u8]) -> Vec<u8> {
    let mut frame = vec![0x01];
    frame.extend_from_slice(&subscription.to_le_bytes());
    frame.extend_from_slice(&time_ns.to_le_bytes());
    frame.extend_from_slice(payload);
    frame
}

/// Waits for the viewer's serverInfo and advertisement; the advertised channels.
fn greeted(viewer: &mut Viewer) -> Vec<Value> {
    let info = text(viewer);
    assert_eq!(info["op"], "serverInfo", "{info}");
    assert_eq!(info["name"], "core3d", "{info}");
    let advertise = text(viewer);
    assert_eq!(advertise["op"], "advertise", "{advertise}");
    advertise["channels"].as_array().unwrap().clone()
}

/// Whether reading `viewer` ends in an error other than a timeout (the server dropped it).
fn dropped(viewer: &mut Viewer) -> bool {
    loop {
        match viewer.read() {
            Ok(_) => {}
            Err(tungstenite::Error::Io(error)) => {
                return !matches!(
                    error.kind(),
                    std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut
                )
            }
            Err(_) => return true,
        }
    }
}

/// Waits until the server has `count` clients.
fn clients_become(server: &LiveServer, count: usize) -> bool {
    let deadline = Instant::now() + WAIT;
    while Instant::now() < deadline {
        if lock(&server.state).clients.len() == count {
            return true;
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    false
}

#[test]
fn a_foxglove_viewer_is_advertised_the_channels_and_gets_what_it_subscribes_to() {
    let mut server = start();
    assert!(!server.wait_for_viewer(Duration::from_millis(20)));
    server.plan("/merge/map/points", POINT_CLOUD);
    server.foxglove("/merge/map/points", POINT_CLOUD, 5, b"first");

    let (mut viewer, response) = connect(&server, Some(SUBPROTOCOL)).unwrap();
    assert_eq!(
        response.headers().get(SEC_WEBSOCKET_PROTOCOL).unwrap(),
        SUBPROTOCOL
    );
    assert!(server.wait_for_viewer(WAIT));
    let channels = greeted(&mut viewer);
    assert_eq!(channels.len(), 1, "{channels:?}");
    let channel = &channels[0];
    assert_eq!(channel["id"], 1);
    assert_eq!(channel["topic"], "/merge/map/points");
    assert_eq!(channel["encoding"], "protobuf");
    assert_eq!(channel["schemaName"], "foxglove.PointCloud");
    assert_eq!(channel["schemaEncoding"], "protobuf");
    let schema = base64::engine::general_purpose::STANDARD
        .decode(channel["schema"].as_str().unwrap())
        .unwrap();
    assert_eq!(schema, &POINT_CLOUD.descriptor_set()[..]);

    // A channel planned later is advertised on its own.
    server.plan("/objects", SCENE_UPDATE);
    let advertise = text(&mut viewer);
    assert_eq!(advertise["op"], "advertise");
    assert_eq!(advertise["channels"][0]["id"], 2);
    assert_eq!(advertise["channels"][0]["topic"], "/objects");

    // Subscribing hands over the latest message at once...
    send(
        &mut viewer,
        json!({"op": "subscribe", "subscriptions": [{"id": 7, "channelId": 1}]}),
    );
    assert_eq!(binary(&mut viewer), expected_message_data(7, 5, b"first"));
    // ...and then the channel's messages, not those of channels it did not subscribe to.
    server.foxglove("/objects", SCENE_UPDATE, 9, b"not subscribed");
    server.foxglove("/merge/map/points", POINT_CLOUD, 1_000_000_123, b"second");
    assert_eq!(
        binary(&mut viewer),
        expected_message_data(7, 1_000_000_123, b"second")
    );

    // Unsubscribed: nothing more. The pong comes after the unsubscribe was handled.
    send(
        &mut viewer,
        json!({"op": "unsubscribe", "subscriptionIds": [7]}),
    );
    viewer
        .send(Message::Ping(Bytes::from_static(b"sync")))
        .unwrap();
    assert_eq!(
        viewer.read().unwrap(),
        Message::Pong(Bytes::from_static(b"sync"))
    );
    server.foxglove("/merge/map/points", POINT_CLOUD, 1_000_000_456, b"third");

    // The server stops with a close frame, the next frame the viewer gets.
    let stopping = std::thread::spawn(move || drop(server));
    assert!(matches!(viewer.read().unwrap(), Message::Close(_)));
    assert!(matches!(
        viewer.read(),
        Err(tungstenite::Error::ConnectionClosed)
    ));
    stopping.join().unwrap();
}

#[test]
fn a_client_that_does_not_offer_the_subprotocol_is_answered_without_one() {
    let server = start();
    // No subprotocol offered: none agreed on, and the client is served.
    let (mut viewer, response) = connect(&server, None).unwrap();
    assert!(response.headers().get(SEC_WEBSOCKET_PROTOCOL).is_none());
    assert!(greeted(&mut viewer).is_empty());
    // Another one offered: the answer agrees on none, which tungstenite's client refuses.
    let refused = connect(&server, Some("wrong.websocket.v1")).unwrap_err();
    assert!(
        matches!(
            refused,
            tungstenite::Error::Protocol(ProtocolError::SecWebSocketSubProtocolError(
                SubProtocolError::NoSubProtocol
            ))
        ),
        "{refused}"
    );

    // The raw answers, to the RFC 6455 example key: the subprotocol among others is agreed
    // on, a wrong one is not.
    for (offered, agreed) in [
        ("other, foxglove.websocket.v1", true),
        ("wrong.websocket.v1", false),
    ] {
        let mut stream = TcpStream::connect(server.address()).unwrap();
        stream.set_read_timeout(Some(WAIT)).unwrap();
        write!(
            stream,
            "GET / HTTP/1.1\r\nHost: {}\r\nUpgrade: websocket\r\nConnection: Upgrade\r\n\
             Sec-WebSocket-Version: 13\r\nSec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\n\
             Sec-WebSocket-Protocol: {offered}\r\n\r\n",
            server.address()
        )
        .unwrap();
        let mut answer = Vec::new();
        let mut byte = [0u8];
        while !answer.ends_with(b"\r\n\r\n") {
            stream.read_exact(&mut byte).unwrap();
            answer.push(byte[0]);
        }
        let answer = String::from_utf8(answer).unwrap().to_ascii_lowercase();
        assert!(answer.starts_with("http/1.1 101"), "{answer}");
        assert!(
            answer.contains("sec-websocket-accept: s3pplmbitxaq9kygzzhzrbk+xoo=\r\n"),
            "{answer}"
        );
        assert_eq!(
            answer.contains("sec-websocket-protocol: foxglove.websocket.v1\r\n"),
            agreed,
            "{answer}"
        );
    }
}

#[test]
fn a_client_that_sends_garbage_is_dropped_and_the_server_goes_on() {
    let mut server = start();
    server.plan("/merge/map/points", POINT_CLOUD);
    server.foxglove("/merge/map/points", POINT_CLOUD, 5, b"first");

    // Garbage instead of a handshake: the connection is closed.
    let mut raw = TcpStream::connect(server.address()).unwrap();
    raw.set_read_timeout(Some(WAIT)).unwrap();
    raw.write_all(b"\x16\x03\x01\x02\x00garbage\r\n\r\n")
        .unwrap();
    let mut rest = Vec::new();
    if let Err(error) = raw.read_to_end(&mut rest) {
        assert_eq!(error.kind(), std::io::ErrorKind::ConnectionReset, "{error}");
    }

    // Garbage after the handshake (a frame with reserved bits and opcode): dropped.
    let (mut garbled, _) = connect(&server, Some(SUBPROTOCOL)).unwrap();
    greeted(&mut garbled);
    garbled.get_mut().write_all(&[0xFF; 64]).unwrap();
    assert!(dropped(&mut garbled));

    // A message over the 1 MiB limit: dropped.
    let (mut flooding, _) = connect(&server, Some(SUBPROTOCOL)).unwrap();
    greeted(&mut flooding);
    let _ = flooding.send(Message::text("x".repeat((1 << 20) + 1)));
    assert!(dropped(&mut flooding));

    // Another client is served as usual, and the run goes on.
    assert!(clients_become(&server, 0));
    let (mut viewer, _) = connect(&server, Some(SUBPROTOCOL)).unwrap();
    assert_eq!(greeted(&mut viewer).len(), 1);
    send(
        &mut viewer,
        json!({"op": "subscribe", "subscriptions": [{"id": 3, "channelId": 1}]}),
    );
    assert_eq!(binary(&mut viewer), expected_message_data(3, 5, b"first"));
    // Requests that are not JSON, or not ones the server knows, are ignored.
    viewer.send(Message::text("{not json")).unwrap();
    send(&mut viewer, json!({"op": "advertise", "channels": 5}));
    viewer.send(Message::binary(vec![1, 2, 3])).unwrap();
    server.foxglove("/merge/map/points", POINT_CLOUD, 6, b"second");
    assert_eq!(binary(&mut viewer), expected_message_data(3, 6, b"second"));
    assert!(clients_become(&server, 1));
}

#[test]
fn a_viewer_that_stops_reading_is_given_up_and_the_run_goes_on() {
    let mut server = start();
    server.set_stall_limit(Duration::from_millis(200));
    server.plan("/merge/map/points", POINT_CLOUD);
    server.foxglove("/merge/map/points", POINT_CLOUD, 1, b"first");
    let (mut stalled, _) = connect(&server, Some(SUBPROTOCOL)).unwrap();
    greeted(&mut stalled);
    send(
        &mut stalled,
        json!({"op": "subscribe", "subscriptions": [{"id": 1, "channelId": 1}]}),
    );
    assert_eq!(binary(&mut stalled), expected_message_data(1, 1, b"first"));
    // The viewer reads nothing more: once the socket's buffers and its queue are full, the
    // recorder's sends wait 200 ms, give the viewer up, and go on.
    let (done, finished) = std::sync::mpsc::sync_channel(1);
    let flood = std::thread::spawn(move || {
        let payload = vec![7u8; 4 << 20];
        for time in 2..42 {
            server.foxglove("/merge/map/points", POINT_CLOUD, time, &payload);
        }
        let _ = done.send(());
        server
    });
    // hang bound: without the stall limit the 40 sends of 4 MB would wait for the viewer forever.
    let sent = finished.recv_timeout(Duration::from_secs(60));
    assert!(
        sent.is_ok(),
        "the recorder still waits for a viewer that stopped reading"
    );
    let server = flood.join().unwrap();
    // A viewer that connects afterwards is served as usual.
    let (mut fresh, _) = connect(&server, Some(SUBPROTOCOL)).unwrap();
    greeted(&mut fresh);
    drop(stalled);
}
