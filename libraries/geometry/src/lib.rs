//! Numeric building blocks shared by the operators and the query resolver: voxel keys,
//! union-find, DBSCAN, a k-d tree, an integer-key hasher, segment distances.

pub mod dbscan;
pub mod fast_hash;
pub mod kdtree;
pub mod segment;
pub mod union_find;
pub mod voxel;
