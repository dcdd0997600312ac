//! Subcommands that live in modules of their own; `main.rs` only hooks them in.

pub mod doctor;
pub mod embed;
