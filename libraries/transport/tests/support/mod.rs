//! What the two-process transport tests share: a free loopback port, and this test binary
//! started again to run one of its ignored tests as the other process.
#![allow(dead_code)]

use std::process::Command;

/// A TCP port on 127.0.0.1 that nothing listens on now.
pub fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

/// This test binary, set to run only the ignored test `name` (the other process of a test).
pub fn rerun_ignored_test(name: &str) -> Command {
    let mut command = Command::new(std::env::current_exe().unwrap());
    command.args([name, "--exact", "--ignored", "--nocapture"]);
    command
}
