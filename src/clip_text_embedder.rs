//! The query resolver's [`TextEmbedder`] backed by a CLIP text network (the one place that
//! joins `core3d-query` and `core3d-models`), so that on an embedded
//! map the resolver mines its top-K candidates by CLIP similarity (paper, "Object Retrieval").

use core3d_api::OperatorError;
use core3d_models::clip::ClipTextEncoder;
use core3d_models::manifest::Manifest;
use core3d_models::{ModelError, SessionConfig};
use core3d_query::map_view::TextEmbedder;
use core3d_query::operator::TextEmbedderOpener;
use std::sync::{Arc, Mutex};

pub struct ClipTextEmbedder {
    // The resolver's trait takes `&self` from any thread; one session, used in turn.
    encoder: Mutex<ClipTextEncoder>,
}

impl ClipTextEmbedder {
    /// Opens the `clip_text` network of `model` (a path, a name under CORE3D_MODELS, or empty
    /// for the one CLIP folder there).
    pub fn open(model: &str, config: &SessionConfig) -> Result<Self, ModelError> {
        let folder = core3d_models::ops::resolve_text_folder("--model", model)?;
        let manifest = Manifest::load(&folder)?;
        let encoder = ClipTextEncoder::open(&manifest, config, 1)?;
        Ok(Self {
            encoder: Mutex::new(encoder),
        })
    }
}

/// What `query_resolver/core3d` calls to open its `model` param.
pub fn opener() -> TextEmbedderOpener {
    Arc::new(|model: &str| {
        let embedder = ClipTextEmbedder::open(model, &SessionConfig::default())
            .map_err(OperatorError::from)?;
        Ok(Box::new(embedder) as Box<dyn TextEmbedder>)
    })
}

impl TextEmbedder for ClipTextEmbedder {
    fn embed(&self, text: &str) -> Result<Vec<f32>, String> {
        let mut encoder = self
            .encoder
            .lock()
            .map_err(|_| "the text encoder failed earlier".to_string())?;
        let mut embeddings = encoder
            .embed(&[text.to_string()])
            .map_err(|e| e.to_string())?;
        embeddings
            .pop()
            .ok_or_else(|| "the text encoder returned nothing".to_string())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn embeds_text_as_the_encoder_does() {
        let folder =
            std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/models/clip-tiny");
        let embedder =
            ClipTextEmbedder::open(folder.to_str().unwrap(), &SessionConfig::default()).unwrap();
        let chair = embedder.embed("a photo of a chair").unwrap();
        let table = embedder.embed("a photo of a table").unwrap();
        assert_eq!(chair.len(), 16);
        assert!((chair.iter().map(|v| v * v).sum::<f32>() - 1.0).abs() < 1e-5);
        assert_ne!(chair, table);
        let manifest = Manifest::load(&folder).unwrap();
        let mut encoder = ClipTextEncoder::open(&manifest, &SessionConfig::default(), 4).unwrap();
        let batch = encoder.embed(&["a photo of a chair".to_string()]).unwrap();
        assert_eq!(batch[0], chair);
    }
}
