//! CLIP on ONNX Runtime: the tokenizer, the image and text encoders, and the crops.

pub mod tokenizer;

pub use tokenizer::ClipTokenizer;
