//! The two-process run over a real link: two network namespaces created by the test, joined by
//! a veth pair, with `tc netem` delay and loss on it, and the map still byte-identical to one
//! process. Needs root and iproute2 (`.ci/run` installs it); when namespaces cannot be created
//! the test says so on stderr and passes, and when the kernel has no netem it runs over the
//! plain veth pair and says that too.

mod distributed_support;

use distributed_support::{core3d, finish, root};
use std::path::Path;
use std::process::{Command, Stdio};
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

/// Two namespaces joined by a veth pair; removed (with the pair) when dropped.
struct Link {
    a: String,
    b: String,
    address_b: String,
    impaired: Result<(), String>,
}

impl Link {
    fn create() -> Result<Link, String> {
        let tag = std::process::id() % 100_000;
        let (a, b) = (format!("c3d{tag}a"), format!("c3d{tag}b"));
        let (va, vb) = (format!("c3d{tag}va"), format!("c3d{tag}vb"));
        let subnet = format!("10.{}.{}", 200 + tag % 50, tag % 250);
        ip(&["netns", "add", &a])?;
        let link = Link {
            b: b.clone(),
            a,
            address_b: format!("{subnet}.2"),
            impaired: Ok(()),
        };
        ip(&["netns", "add", &b])?;
        ip(&["link", "add", &va, "type", "veth", "peer", "name", &vb])?;
        ip(&["link", "set", &va, "netns", &link.a])?;
        ip(&["link", "set", &vb, "netns", &b])?;
        ip(&[
            "-n",
            &link.a,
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
        for (ns, dev) in [(&link.a, &va), (&b, &vb)] {
            ip(&["-n", ns, "link", "set", dev, "up"])?;
            ip(&["-n", ns, "link", "set", "lo", "up"])?;
        }
        let mut link = link;
        // 20 ms delay and 1% loss each way.
        link.impaired = [(&link.a.clone(), &va), (&b, &vb)]
            .into_iter()
            .try_for_each(|(ns, dev)| {
                ip(&[
                    "netns", "exec", ns, "tc", "qdisc", "add", "dev", dev, "root", "netem",
                    "delay", "20ms", "loss", "1%",
                ])
            });
        Ok(link)
    }
}

impl Drop for Link {
    fn drop(&mut self) {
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
    let link = match Link::create() {
        Ok(link) => link,
        Err(why) => {
            eprintln!(
                "NOT RUN: cannot create network namespaces here ({why}); this test needs root and iproute2"
            );
            return;
        }
    };
    match &link.impaired {
        Ok(()) => eprintln!("netem: 20 ms delay and 1% loss each way on the veth pair"),
        Err(why) => eprintln!(
            "NETEM UNAVAILABLE ({why}): the kernel has no sch_netem; running over the plain veth pair between the namespaces"
        ),
    }
    let dir = tempfile::tempdir().unwrap();
    let (single, mapper) = (dir.path().join("single"), dir.path().join("mapper"));
    let fast = ["--set", "masks.stride=8"];
    let mut args = vec![
        "run",
        "graphs/distributed-2.yaml",
        "-q",
        "--out",
        single.to_str().unwrap(),
    ];
    args.extend_from_slice(&fast);
    let (code, stderr, _) = finish(core3d(&args).spawn().unwrap(), Duration::from_secs(240));
    assert_eq!(code, Some(0), "{stderr}");

    let endpoint = format!("tcp/{}:7447", link.address_b);
    let side = |machine: &'static str, flag: &'static str, out: &Path| {
        let mut args = vec![
            "run",
            "graphs/distributed-2.yaml",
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
    let (m, m_err, _) = finish(listener, Duration::from_secs(300));
    let (s, s_err, _) = finish(connector, Duration::from_secs(300));
    assert_eq!(m, Some(0), "mapper: {m_err}");
    assert_eq!(s, Some(0), "sensor: {s_err}");
    let expected = std::fs::read(single.join("map.c3d")).unwrap();
    let found = std::fs::read(mapper.join("map.c3d")).expect("the mapper wrote no map.c3d");
    assert!(expected.len() > 1000);
    assert!(
        expected == found,
        "map.c3d over the veth pair differs from the single-process run"
    );
}
