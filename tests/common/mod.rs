//! Helpers shared by the integration tests.
#![allow(dead_code)]

pub mod mesh_distance;

use std::path::{Path, PathBuf};

/// The repository root.
pub fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

pub fn replica_sample() -> PathBuf {
    root().join("examples/data/replica-office0-4f")
}

pub fn threedmatch_sample() -> PathBuf {
    root().join("tests/data/3dmatch-5f")
}

/// Copies a folder tree (for tests that damage a recording).
pub fn copy_tree(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).unwrap();
    for entry in std::fs::read_dir(from).unwrap() {
        let entry = entry.unwrap();
        let target = to.join(entry.file_name());
        if entry.file_type().unwrap().is_dir() {
            copy_tree(&entry.path(), &target);
        } else {
            std::fs::copy(entry.path(), target).unwrap();
        }
    }
}
