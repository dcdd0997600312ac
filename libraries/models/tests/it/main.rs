//! The model layer's integration tests as one test binary (`missing_library.rs` stays a binary
//! of its own: onnxruntime is loaded once per process, and it checks the load failing).

mod support;

mod fixed_batch;
mod model_layer;
mod ovseg;
mod pillow_resize;
mod sam_analytic;
