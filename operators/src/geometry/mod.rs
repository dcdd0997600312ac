//! Geometry shared by several operators: voxel keys, union-find, DBSCAN.

pub mod dbscan;
pub mod fast_hash;
pub mod kdtree;
pub mod union_find;
pub mod voxel;
