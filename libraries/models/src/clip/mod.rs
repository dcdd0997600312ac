//! CLIP on ONNX Runtime: the tokenizer, the image and text encoders, the crops and the
//! context-aware combination.

pub mod context;
pub mod crops;
pub mod encoders;
pub mod neighbors;
pub mod ovseg;
pub mod tokenizer;

pub use context::{ContextEmbedder, ContextParams, CropKind, MaskEmbedding};
pub use encoders::{cosine, l2_normalise, ClipImageEncoder, ClipTextEncoder};
pub use tokenizer::ClipTokenizer;
