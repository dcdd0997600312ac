//! The built-in core3d operators, one module per operator family. Each module exports its
//! descriptors; [`builtin`] lists them all for the registry.

pub mod back_projector;
pub mod frame_source;
pub mod map_writer;
pub mod mask_generator;
pub mod merger;
pub mod oracle;
pub mod util;

use core3d_api::OperatorDescriptor;

/// Every built-in operator kind.
pub fn builtin() -> Vec<OperatorDescriptor> {
    let mut all = Vec::new();
    all.extend(frame_source::descriptors());
    all.extend(mask_generator::descriptors());
    all.extend(back_projector::descriptors());
    all.extend(merger::descriptors());
    all.extend(map_writer::descriptors());
    all.push(map_writer::scene_writer::descriptor());
    all.extend(oracle::descriptors());
    all.extend(util::descriptors());
    all
}

#[cfg(test)]
mod tests {
    #[test]
    fn kind_names_are_unique() {
        let mut kinds: Vec<String> = super::builtin().into_iter().map(|d| d.kind).collect();
        let count = kinds.len();
        kinds.sort();
        kinds.dedup();
        assert_eq!(kinds.len(), count);
    }
}
pub mod ground_truth;
