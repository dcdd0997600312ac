//! Zenoh user/password authentication between two processes on 127.0.0.1 (feature `auth`):
//! `cargo test -p core3d-transport --features auth --test auth`. The listener (this test
//! process) accepts only the users of its dictionary; a connecting process (this binary again,
//! as the ignored test `connecting_process`) with the right password joins the run, one with a
//! wrong password is refused and never sees the listener's liveliness token.
#![cfg(feature = "auth")]

use core3d_test_support::{free_port, rerun_ignored_test};
use core3d_transport::{NetworkOptions, Peer};
use std::path::{Path, PathBuf};
use std::time::Duration;

const GRAPH: &str = "auth";

/// A --zenoh-config file for `user` with `password`, checking peers against `dictionary`.
fn config_file(dir: &Path, user: &str, password: &str, dictionary: &Path) -> PathBuf {
    let path = dir.join(format!("{user}-{password}.json5"));
    std::fs::write(
        &path,
        format!(
            "{{ transport: {{ auth: {{ usrpwd: {{ user: '{user}', password: '{password}', \
             dictionary_file: '{}' }} }} }} }}",
            dictionary.display()
        ),
    )
    .unwrap();
    path
}

/// Whether a process connecting as `mapper` with `password` joins the listener's run.
fn connects_with(password: &str) -> (bool, String) {
    let dir = std::env::temp_dir().join(format!("core3d-auth-{}-{password}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let dictionary = dir.join("users.txt");
    std::fs::write(&dictionary, "sensor:sensor-secret\nmapper:mapper-secret\n").unwrap();
    let endpoint = format!("tcp/127.0.0.1:{}", free_port());
    let listener = NetworkOptions {
        config_file: Some(config_file(&dir, "sensor", "sensor-secret", &dictionary)),
        listen: vec![endpoint.clone()],
        peer_timeout: Duration::from_secs(20),
        ..NetworkOptions::default()
    };
    let _peer = Peer::open(GRAPH, "sensor", &listener).unwrap();
    let output = rerun_ignored_test("connecting_process")
        .env("CORE3D_AUTH_ENDPOINT", &endpoint)
        .env(
            "CORE3D_AUTH_CONFIG",
            config_file(&dir, "mapper", password, &dictionary),
        )
        .output()
        .unwrap();
    std::fs::remove_dir_all(&dir).unwrap();
    let said = String::from_utf8_lossy(&output.stdout).to_string()
        + &String::from_utf8_lossy(&output.stderr);
    (output.status.success(), said)
}

#[test]
fn a_peer_with_the_right_password_joins() {
    let (joined, said) = connects_with("mapper-secret");
    assert!(joined, "{said}");
    assert!(said.contains("JOINED"), "{said}");
}

#[test]
fn a_peer_with_a_wrong_password_is_refused() {
    let (joined, said) = connects_with("guess");
    assert!(!joined, "{said}");
    assert!(
        said.contains("gave up after 3s (--peer-timeout) waiting for machine `sensor`"),
        "{said}"
    );
}

/// The connecting side of the tests above; does nothing unless started by them.
#[test]
#[ignore = "started as a child process by the auth tests"]
fn connecting_process() {
    let Ok(endpoint) = std::env::var("CORE3D_AUTH_ENDPOINT") else {
        eprintln!("connecting_process: started by the other tests only");
        return;
    };
    let options = NetworkOptions {
        config_file: Some(std::env::var("CORE3D_AUTH_CONFIG").unwrap().into()),
        connect: vec![endpoint],
        peer_timeout: Duration::from_secs(3),
        ..NetworkOptions::default()
    };
    let peer = Peer::open(GRAPH, "mapper", &options).unwrap();
    peer.wait_for(&["sensor".to_string()])
        .unwrap_or_else(|error| panic!("{error}"));
    println!("JOINED");
}
