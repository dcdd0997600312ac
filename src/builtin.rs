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

    #[test]
    fn every_param_of_every_kind_is_documented_once() {
        for descriptor in descriptors() {
            let mut names: Vec<&str> = Vec::new();
            for param in &descriptor.params {
                assert!(
                    !param.doc.trim().is_empty(),
                    "{}: param `{}` has no doc comment",
                    descriptor.kind,
                    param.name
                );
                assert!(
                    !names.contains(&param.name.as_str()),
                    "{}: param `{}` is documented twice (a flattened group repeats it)",
                    descriptor.kind,
                    param.name
                );
                names.push(&param.name);
            }
        }
    }

    #[test]
    #[cfg(feature = "models")]
    fn model_kinds_share_one_session_group() {
        // Every kind with a `model` param, but the resolver's: there an empty `model` means
        // mining candidates by label, not "find the folder" (ARCHITECTURE.md, core3d-models).
        let model_kinds: Vec<_> = descriptors()
            .into_iter()
            .filter(|d| d.params.iter().any(|p| p.name == "model"))
            .filter(|d| d.kind != "query_resolver/core3d")
            .collect();
        let kinds: Vec<&str> = model_kinds.iter().map(|d| d.kind.as_str()).collect();
        assert_eq!(
            kinds.len(),
            5,
            "the model kinds changed: {kinds:?}; check their session params"
        );
        for descriptor in &model_kinds {
            let kind = &descriptor.kind;
            let session: Vec<&str> = descriptor
                .params
                .iter()
                .map(|p| p.name.as_str())
                .filter(|name| ["model", "intra_op_threads", "execution_provider"].contains(name))
                .collect();
            assert_eq!(
                session,
                ["model", "intra_op_threads", "execution_provider"],
                "{kind}"
            );
            let model = descriptor
                .params
                .iter()
                .find(|p| p.name == "model")
                .expect("model");
            assert!(
                model.doc.starts_with("model folder: a path"),
                "{kind}: {}",
                model.doc
            );
        }
    }
}
