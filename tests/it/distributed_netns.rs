//! The two-process run over a real, impaired link: two network namespaces created by the test,
//! 20 ms delay and 1% loss each way, and the map still byte-identical to one process. The link
//! is a veth pair with `tc netem` where the kernel has netem, otherwise a TUN device in each
//! namespace joined by `tests/netns/impair_relay.py`, which forwards IP packets in user space
//! with the same delay and seeded loss. Needs root and iproute2 (`.ci/run` installs it); when
//! namespaces cannot be created the test fails, saying why.

use crate::distributed_support::{core3d, finish, root};
use std::io::{BufRead, BufReader, Read};
use std::path::Path;
use std::process::{Child, ChildStdout, Command, Stdio};
use std::time::Duration;

fn ip(args: &[&str]) -> Result<(), String> {
    let output = Command::new("ip")
        .args(args)
        .stdout(Stdio::null())
        .output()
        .map_err(|e| format!("ip: {e}"))?;
    if output.status.success() {
        Ok(())
    } else {
        Err(format!(
            "ip {}: {}",
            args.join(" "),
            String::from_utf8_lossy(&output.stderr).trim()
        ))
    }
}

/// How the link between the namespaces is delayed and made lossy.
enum Impairment {
    /// `tc netem` on both ends of the veth pair.
    Netem,
    /// The kernel has no netem: `tests/netns/impair_relay.py` forwards IP packets between a
    /// TUN device in each namespace, in user space, with the same delay and loss.
    Relay {
        netem_error: String,
        process: Child,
        stdout: BufReader<ChildStdout>,
    },
}

/// Two namespaces joined by a veth pair (and, without netem, by the relay's TUN pair); removed
/// when dropped.
struct Link {
    a: String,
    b: String,
    /// The address of namespace `b` on the impaired path.
    address_b: String,
    impairment: Impairment,
}

const RELAY: &str = "tests/netns/impair_relay.py";

/// Python for the relay and the probe: stdlib only, so any Python 3 does.
fn python3() -> String {
    std::env::var("CORE3D_PYTHON").unwrap_or_else(|_| "python3".to_string())
}

impl Link {
    fn create() -> Result<Link, String> {
        let tag = std::process::id() % 100_000;
        let (a, b) = (format!("c3d{tag}a"), format!("c3d{tag}b"));
        let (va, vb) = (format!("c3d{tag}va"), format!("c3d{tag}vb"));
        let subnet = format!("10.{}.{}", 200 + tag % 50, tag % 250);
        ip(&["netns", "add", &a])?;
        let mut link = Link {
            b: b.clone(),
            a: a.clone(),
            address_b: format!("{subnet}.2"),
            impairment: Impairment::Netem,
        };
        ip(&["netns", "add", &b])?;
        ip(&["link", "add", &va, "type", "veth", "peer", "name", &vb])?;
        ip(&["link", "set", &va, "netns", &a])?;
        ip(&["link", "set", &vb, "netns", &b])?;
        ip(&[
            "-n",
            &a,
            "addr",
            "add",
            &format!("{subnet}.1/24"),
            "dev",
            &va,
        ])?;
        ip(&[
            "-n",
            &b,
            "addr",
            "add",
            &format!("{subnet}.2/24"),
            "dev",
            &vb,
        ])?;
        for (ns, dev) in [(&a, &va), (&b, &vb)] {
            ip(&["-n", ns, "link", "set", dev, "up"])?;
            ip(&["-n", ns, "link", "set", "lo", "up"])?;
        }
        // 20 ms delay and 1% loss each way.
        let netem = [(&a, &va), (&b, &vb)]
            .into_iter()
            .try_for_each(|(ns, dev)| {
                ip(&[
                    "netns", "exec", ns, "tc", "qdisc", "add", "dev", dev, "root", "netem",
                    "delay", "20ms", "loss", "1%",
                ])
            });
        if let Err(netem_error) = netem {
            // Namespaces work but neither impairment does: said as loudly as missing namespaces
            // (the link is dropped, so the namespaces go too).
            let no_netem = netem_error.clone();
            link.impairment = Link::relay(&a, &b, tag, netem_error).map_err(|why| {
                format!("the link cannot be impaired: no netem ({no_netem}) and no user-space relay ({why})")
            })?;
            link.address_b = format!("10.{}.{}.2", 250 + tag % 5, tag % 250);
        }
        Ok(link)
    }

    /// Starts the relay, moves its TUN devices into the namespaces and gives them their own
    /// point-to-point addresses.
    fn relay(a: &str, b: &str, tag: u32, netem_error: String) -> Result<Impairment, String> {
        let (ta, tb) = (format!("c3d{tag}ta"), format!("c3d{tag}tb"));
        let mut process = Command::new(python3())
            .args([
                RELAY,
                "relay",
                &ta,
                &tb,
                "--delay-ms",
                "20",
                "--loss",
                "0.01",
            ])
            .current_dir(root())
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .stderr(Stdio::inherit())
            .spawn()
            .map_err(|e| format!("no netem ({netem_error}) and cannot start {RELAY}: {e}"))?;
        let mut stdout = BufReader::new(process.stdout.take().expect("piped stdout"));
        let mut ready = String::new();
        let _ = stdout.read_line(&mut ready);
        let relay = Impairment::Relay {
            netem_error,
            process,
            stdout,
        };
        if ready.trim() != "ready" {
            return Err(format!(
                "{RELAY} did not open its TUN devices (needs /dev/net/tun)"
            ));
        }
        let prefix = format!("10.{}.{}", 250 + tag % 5, tag % 250);
        for (ns, dev, local, peer) in [(a, &ta, 1, 2), (b, &tb, 2, 1)] {
            ip(&["link", "set", dev, "netns", ns])?;
            ip(&[
                "-n",
                ns,
                "addr",
                "add",
                &format!("{prefix}.{local}"),
                "peer",
                &format!("{prefix}.{peer}"),
                "dev",
                dev,
            ])?;
            ip(&["-n", ns, "link", "set", dev, "up"])?;
        }
        Ok(relay)
    }

    /// Closes the relay's stdin and returns its counts (packets forwarded, dropped) over both
    /// ways; `None` under netem.
    fn relay_counts(&mut self) -> Option<(u64, u64)> {
        let Impairment::Relay {
            process, stdout, ..
        } = &mut self.impairment
        else {
            return None;
        };
        drop(process.stdin.take());
        let mut report = String::new();
        stdout.read_to_string(&mut report).unwrap();
        assert!(
            process.wait().unwrap().success(),
            "{RELAY} failed: {report}"
        );
        eprintln!("relay report: {}", report.trim());
        let words: Vec<&str> = report.split_whitespace().collect();
        match words.as_slice() {
            ["forwarded", forwarded, "dropped", dropped, ..] => {
                Some((forwarded.parse().unwrap(), dropped.parse().unwrap()))
            }
            _ => panic!("unexpected report from {RELAY}: {report:?}"),
        }
    }

    /// Round trip from `a` to `b` on the impaired path, timed by a refused TCP connect (port 9,
    /// where nobody listens).
    fn rtt_ms(&self) -> f64 {
        let output = Command::new("ip")
            .args(["netns", "exec", &self.a, &python3(), RELAY, "probe"])
            .args([&self.address_b, "9"])
            .current_dir(root())
            .output()
            .unwrap();
        let text = String::from_utf8_lossy(&output.stdout);
        let rtt = text
            .trim()
            .strip_prefix("rtt_ms ")
            .and_then(|ms| ms.parse().ok());
        rtt.unwrap_or_else(|| {
            panic!(
                "probe failed: {text} {}",
                String::from_utf8_lossy(&output.stderr)
            )
        })
    }
}

/// TCP segments retransmitted in namespace `ns` so far (`RetransSegs` of its /proc/net/snmp).
fn tcp_retransmissions(ns: &str) -> u64 {
    let output = Command::new("ip")
        .args(["netns", "exec", ns, "cat", "/proc/net/snmp"])
        .output()
        .unwrap();
    let snmp = String::from_utf8_lossy(&output.stdout);
    let mut tcp = snmp.lines().filter(|line| line.starts_with("Tcp:"));
    let (names, values) = (tcp.next().unwrap_or(""), tcp.next().unwrap_or(""));
    names
        .split_whitespace()
        .zip(values.split_whitespace())
        .find(|(name, _)| *name == "RetransSegs")
        .and_then(|(_, value)| value.parse().ok())
        .unwrap_or_else(|| panic!("no Tcp RetransSegs in /proc/net/snmp of {ns}: {snmp}"))
}

impl Drop for Link {
    fn drop(&mut self) {
        if let Impairment::Relay { process, .. } = &mut self.impairment {
            let _ = process.kill();
            let _ = process.wait();
        }
        let _ = ip(&["netns", "del", &self.a]);
        let _ = ip(&["netns", "del", &self.b]);
    }
}

fn in_namespace(ns: &str, args: &[&str]) -> std::process::Child {
    Command::new("ip")
        .args(["netns", "exec", ns, env!("CARGO_BIN_EXE_core3d")])
        .args(args)
        .current_dir(root())
        .env_remove("RUST_LOG")
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap()
}

#[test]
fn two_namespaces_over_a_lossy_delayed_veth_write_the_single_process_map() {
    let mut link = match Link::create() {
        Ok(link) => link,
        // A check that cannot run fails: it never passes unchecked.
        Err(why) => panic!(
            "cannot set up the namespaces: {why}; this test needs root, iproute2, and netem or /dev/net/tun with python3 (`.ci/run` installs iproute2 and runs as root)"
        ),
    };
    match &link.impairment {
        Impairment::Netem => {
            eprintln!("impairment: netem, 20 ms delay and 1% loss each way on the veth pair")
        }
        Impairment::Relay { netem_error, .. } => eprintln!(
            "impairment: user-space relay ({RELAY}, TUN pair, 20 ms delay and 1% seeded loss each way), since netem is unavailable: {netem_error}"
        ),
    }
    let rtt = link.rtt_ms();
    eprintln!("measured round trip (refused TCP connect): {rtt:.1} ms");
    assert!(
        rtt >= 40.0,
        "the path is not delayed: round trip {rtt:.1} ms"
    );
    // Both bundled distributed graphs over the same impaired link: the split pipeline and the
    // back-projector's workers spread over the two namespaces.
    // A port of its own per run, so the second listener never meets the first's TIME_WAIT.
    for (graph, port) in [
        ("graphs/distributed-2.yaml", 7447),
        ("graphs/distributed-replicas.yaml", 7448),
    ] {
        over_the_link(&link, graph, port);
    }
    let retransmitted = tcp_retransmissions(&link.a) + tcp_retransmissions(&link.b);
    eprintln!("TCP segments retransmitted in the namespaces: {retransmitted}");
    assert!(retransmitted > 0, "TCP saw no loss on the link");
    if let Some((forwarded, dropped)) = link.relay_counts() {
        assert!(
            dropped > 0,
            "the relay dropped nothing ({forwarded} forwarded)"
        );
        assert!(
            forwarded > 1000,
            "the runs hardly used the relay: {forwarded} packets"
        );
    }
}

/// Runs `graph` in one process, then as `mapper` (namespace b, listening on `port`) and
/// `sensor` (namespace a) over the link, and checks the two maps are byte-identical.
fn over_the_link(link: &Link, graph: &str, port: u16) {
    let dir = tempfile::tempdir().unwrap();
    let (single, mapper) = (dir.path().join("single"), dir.path().join("mapper"));
    let fast = ["--set", "masks.stride=8"];
    let mut args = vec!["run", graph, "-q", "--out", single.to_str().unwrap()];
    args.extend_from_slice(&fast);
    let (code, stderr, _) = finish(core3d(&args).spawn().unwrap(), Duration::from_secs(240));
    assert_eq!(code, Some(0), "{stderr}");

    let endpoint = format!("tcp/{}:{port}", link.address_b);
    let side = |machine: &'static str, flag: &'static str, out: &Path| {
        let mut args = vec![
            "run",
            graph,
            "-q",
            "--machine",
            machine,
            flag,
            &endpoint,
            "--peer-timeout",
            "30",
            "--out",
        ];
        args.push(out.to_str().unwrap());
        args.extend_from_slice(&fast);
        let ns = if machine == "mapper" {
            &link.b
        } else {
            &link.a
        };
        in_namespace(ns, &args)
    };
    let listener = side("mapper", "--listen", &mapper);
    let connector = side("sensor", "--connect", &dir.path().join("sensor"));
    let (m, m_err, took) = finish(listener, Duration::from_secs(300));
    let (s, s_err, _) = finish(connector, Duration::from_secs(300));
    eprintln!(
        "{graph}: two-process run over the impaired link: {:.1} s",
        took.as_secs_f64()
    );
    assert_eq!(m, Some(0), "{graph}: mapper: {m_err}");
    assert_eq!(s, Some(0), "{graph}: sensor: {s_err}");
    let expected = std::fs::read(single.join("map.c3d")).unwrap();
    let found = std::fs::read(mapper.join("map.c3d")).expect("the mapper wrote no map.c3d");
    assert!(expected.len() > 1000);
    assert!(
        expected == found,
        "{graph}: map.c3d over the veth pair differs from the single-process run"
    );
}
