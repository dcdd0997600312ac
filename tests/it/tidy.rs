//! The invariants of ARCHITECTURE.md that code can check, checked (as rust-analyzer's tidy
//! tests do): the crate dependency graph, clap only in the binary, no unbounded channel, no
//! wall-clock assertion that is not a bound on a hang.

use core3d_test_support::root;
use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

/// Each workspace crate's normal (non-dev) dependencies among the workspace crates, and its
/// other normal dependencies.
struct Dependencies {
    internal: BTreeMap<String, BTreeSet<String>>,
    external: BTreeMap<String, BTreeSet<String>>,
    dev_only: BTreeMap<String, BTreeSet<String>>,
}

fn dependencies() -> Dependencies {
    let output = std::process::Command::new(env!("CARGO"))
        .args([
            "metadata",
            "--format-version",
            "1",
            "--no-deps",
            "--offline",
        ])
        .current_dir(root())
        .output()
        .expect("cargo metadata runs");
    assert!(
        output.status.success(),
        "cargo metadata: {}",
        String::from_utf8_lossy(&output.stderr)
    );
    let metadata: serde_json::Value = serde_json::from_slice(&output.stdout).unwrap();
    let mut found = Dependencies {
        internal: BTreeMap::new(),
        external: BTreeMap::new(),
        dev_only: BTreeMap::new(),
    };
    for package in metadata["packages"].as_array().unwrap() {
        let name = package["name"].as_str().unwrap().to_string();
        let (internal, external, dev_only) = (
            found.internal.entry(name.clone()).or_default(),
            found.external.entry(name.clone()).or_default(),
            found.dev_only.entry(name).or_default(),
        );
        for dependency in package["dependencies"].as_array().unwrap() {
            let dep = dependency["name"].as_str().unwrap().to_string();
            let dev = dependency["kind"].as_str() == Some("dev");
            match (dep.starts_with("core3d"), dev) {
                (_, true) => {
                    dev_only.insert(dep);
                }
                (true, false) => {
                    internal.insert(dep);
                }
                (false, false) => {
                    external.insert(dep);
                }
            }
        }
    }
    found
}

#[test]
fn each_library_depends_only_on_the_layers_below_it() {
    // The layers of ARCHITECTURE.md; `core3d` (the binary) may depend on every crate.
    let allowed: &[(&str, &[&str])] = &[
        ("core3d-api-derive", &[]),
        ("core3d-api", &["core3d-api-derive"]),
        ("core3d-wire", &[]),
        ("core3d-geometry", &[]),
        ("core3d-test-support", &[]),
        ("core3d-transport", &["core3d-wire"]),
        ("core3d-framework", &["core3d-api", "core3d-transport"]),
        ("core3d-operators", &["core3d-api", "core3d-geometry"]),
        ("core3d-query", &["core3d-api", "core3d-geometry"]),
        ("core3d-recording", &["core3d-api"]),
        ("core3d-models", &["core3d-api", "core3d-operators"]),
    ];
    let found = dependencies();
    let known: BTreeSet<&str> = allowed.iter().map(|(name, _)| *name).collect();
    for name in found.internal.keys() {
        assert!(
            known.contains(name.as_str()) || name == "core3d",
            "{name} is a new workspace crate: give it a layer in this test and in ARCHITECTURE.md"
        );
    }
    for (name, may_use) in allowed {
        let uses = &found.internal[*name];
        let may: BTreeSet<String> = may_use.iter().map(|s| s.to_string()).collect();
        let extra: Vec<&String> = uses.difference(&may).collect();
        assert!(extra.is_empty(), "{name} must not depend on {extra:?}");
    }
}

#[test]
fn the_framework_sees_no_operator_crate() {
    let found = dependencies();
    for operator_crate in [
        "core3d-operators",
        "core3d-models",
        "core3d-query",
        "core3d-recording",
    ] {
        assert!(!found.internal["core3d-framework"].contains(operator_crate));
    }
}

#[test]
fn test_support_is_a_dev_dependency_only() {
    let found = dependencies();
    for (name, uses) in &found.internal {
        assert!(
            !uses.contains("core3d-test-support"),
            "{name} depends on core3d-test-support outside [dev-dependencies]"
        );
    }
}

#[test]
fn heavy_crates_live_in_one_library_each() {
    // (crate, the only workspace crate that may depend on it)
    let owners = [
        ("clap", "core3d"),
        ("ort", "core3d-models"),
        ("mcap", "core3d-recording"),
        ("zenoh", "core3d-transport"),
        ("ureq", "core3d-query"),
    ];
    let found = dependencies();
    for (dependency, owner) in owners {
        for (name, uses) in &found.external {
            if uses.contains(dependency) {
                assert_eq!(name, owner, "{name} depends on {dependency}");
            }
        }
    }
}

/// Every `.rs` file under `dirs` of the repository, fuzz targets and build output aside.
fn rust_files(dirs: &[&str]) -> Vec<PathBuf> {
    fn walk(dir: &Path, files: &mut Vec<PathBuf>) {
        let Ok(entries) = std::fs::read_dir(dir) else {
            return;
        };
        for entry in entries.flatten() {
            let path = entry.path();
            if path.is_dir() {
                if !path.ends_with("target") {
                    walk(&path, files);
                }
            } else if path.extension().is_some_and(|e| e == "rs") && !path.ends_with(file!()) {
                // (This file names the patterns it looks for.)
                files.push(path);
            }
        }
    }
    let mut files = Vec::new();
    for dir in dirs {
        walk(&root().join(dir), &mut files);
    }
    assert!(files.len() > 100, "found only {} Rust files", files.len());
    files
}

/// `(file, line number, line)` of every line of `files` for which `matches` holds and whose
/// line, or one of the `context` lines before it, does not contain `marker`.
fn unmarked(
    files: &[PathBuf],
    matches: impl Fn(&str) -> bool,
    marker: &str,
    context: usize,
) -> Vec<String> {
    let mut found = Vec::new();
    for file in files {
        let text = std::fs::read_to_string(file).unwrap();
        let lines: Vec<&str> = text.lines().collect();
        for (index, line) in lines.iter().enumerate() {
            if !matches(line) {
                continue;
            }
            let from = index.saturating_sub(context);
            if !lines[from..=index].iter().any(|l| l.contains(marker)) {
                let relative = file.strip_prefix(root()).unwrap_or(file);
                found.push(format!(
                    "{}:{}: {}",
                    relative.display(),
                    index + 1,
                    line.trim()
                ));
            }
        }
    }
    found
}

#[test]
fn clap_is_named_only_in_the_binary() {
    let libraries = rust_files(&["libraries", "operators"]);
    let named = unmarked(&libraries, |line| line.contains("clap"), "\u{0}", 0);
    assert!(named.is_empty(), "clap outside the binary: {named:#?}");
}

/// An unbounded channel call: `std::sync::mpsc::channel()` or crossbeam's `unbounded()`.
fn is_unbounded_channel(line: &str) -> bool {
    let code = line.split("//").next().unwrap_or("");
    code.contains("channel()") || code.contains("unbounded()") || code.contains("unbounded::<")
}

#[test]
fn every_unbounded_channel_says_what_bounds_it() {
    let files = rust_files(&["src", "libraries", "operators", "tests", "examples"]);
    let found = unmarked(&files, is_unbounded_channel, "bounded by", 2);
    assert!(
        found.is_empty(),
        "unbounded channels without a `bounded by ...` comment on the line or the two before: {found:#?}"
    );
}

/// An assertion that compares a measured duration: a bound on time.
fn is_time_assertion(line: &str) -> bool {
    let code = line.split("//").next().unwrap_or("");
    // `> Duration::ZERO` says a time was measured at all, not how long it was.
    code.contains("assert")
        && !code.contains("Duration::ZERO")
        && [
            "elapsed() <",
            "elapsed() >",
            "took <",
            "took >",
            "< Duration::",
            "> Duration::",
            ">= Duration::",
            "<= Duration::",
        ]
        .iter()
        .any(|pattern| code.contains(pattern))
}

#[test]
fn time_is_asserted_only_as_a_bound_on_a_hang() {
    // Speed is measured by `core3d bench`; a test may bound a wait, a hang or a fail-fast path,
    // and says so with a `hang bound:` comment on the line or the three before.
    let files = rust_files(&["src", "libraries", "operators", "tests", "examples"]);
    let found = unmarked(&files, is_time_assertion, "hang bound:", 3);
    assert!(
        found.is_empty(),
        "time assertions without a `hang bound:` comment: {found:#?}"
    );
}

#[test]
fn the_checks_recognise_what_they_look_for() {
    assert!(is_unbounded_channel(
        "let (a, b) = std::sync::mpsc::channel();"
    ));
    assert!(is_unbounded_channel(
        "let (a, b) = crossbeam_channel::unbounded();"
    ));
    assert!(!is_unbounded_channel("let (a, b) = bounded(4);"));
    assert!(!is_unbounded_channel("// no channel() here"));
    assert!(is_time_assertion(
        "assert!(took < Duration::from_secs(10));"
    ));
    assert!(is_time_assertion("assert!(started.elapsed() < limit);"));
    assert!(!is_time_assertion(
        "assert_eq!(a, Some(130), \"after {took:?}\");"
    ));
}
