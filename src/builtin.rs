//! The built-in operator kinds: the one list that names every operator crate. The framework
//! (`core3d-framework`) cannot see any of them; this crate hands them to it as descriptors.

use core3d_framework::Registry;

/// A registry holding every built-in kind this build has (see the crate's features).
pub fn registry() -> Registry {
    let mut registry = Registry::new();
    for descriptor in descriptors() {
        // Kind names are unique across the crates (tested below), so this cannot fail.
        if let Err(duplicate) = registry.register(descriptor) {
            unreachable!("{duplicate}");
        }
    }
    registry
}

fn descriptors() -> Vec<core3d_api::OperatorDescriptor> {
    #[allow(unused_mut)]
    let mut all = core3d_operators::builtin();
    #[cfg(feature = "models")]
    all.extend(core3d_models::descriptors());
    #[cfg(feature = "query")]
    all.extend(core3d_query::operator::descriptors(text_embedder_opener()));
    #[cfg(feature = "recording")]
    all.extend(core3d_recording::descriptors());
    #[cfg(feature = "distributed")]
    all.push(core3d_framework::distributed::external::descriptor());
    all
}

/// With the model layer, `query_resolver/core3d`'s `model` param opens a CLIP text network.
#[cfg(feature = "query")]
fn text_embedder_opener() -> Option<core3d_query::operator::TextEmbedderOpener> {
    #[cfg(feature = "models")]
    return Some(crate::clip_text_embedder::opener());
    #[cfg(not(feature = "models"))]
    None
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn kind_names_are_unique_across_the_crates() {
        let mut kinds: Vec<String> = descriptors().into_iter().map(|d| d.kind).collect();
        let count = kinds.len();
        kinds.sort();
        kinds.dedup();
        assert_eq!(kinds.len(), count);
        assert_eq!(registry().kinds().count(), count);
    }
}
