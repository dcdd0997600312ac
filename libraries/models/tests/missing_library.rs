//! With no onnxruntime library, opening a model fails with the one command to run. Its own test
//! binary: the library is loaded once per process.

use core3d_models::{Manifest, ModelError, ModelSession, SessionConfig, Task};
use std::path::Path;

#[test]
fn missing_library_names_the_setup_command() {
    std::env::set_var("ORT_DYLIB_PATH", "/nonexistent/libonnxruntime.so.1.31.1");
    let folder = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../tests/models/clip-tiny");
    let manifest = Manifest::load(&folder).unwrap();
    let error =
        ModelSession::open(&manifest, Task::ClipImage, &SessionConfig::default()).unwrap_err();
    assert!(
        matches!(error, ModelError::LibraryNotFound { .. }),
        "{error}"
    );
    let text = error.to_string();
    assert!(text.contains("run `scripts/setup`"), "{text}");
    assert!(
        text.contains("/nonexistent/libonnxruntime.so.1.31.1"),
        "{text}"
    );
}
