//! Natural-language retrieval over the object map (paper, "Object Retrieval"): parse the
//! query, mine candidates, verify them in views, ground orientation, choose. Every stage is a
//! strategy chosen in params; the defaults need no network (deterministic parser, geometric
//! resolver), the LLM/VLM strategies talk to any OpenAI-compatible chat endpoint.

pub mod chat;
pub mod frames;
pub mod fronts;
pub mod llm;
pub mod map_view;
pub mod model;
pub mod operator;
pub mod orientation;
pub mod parse;
pub mod relations;
pub mod resolver;
pub mod sides;
pub mod views;
pub mod wall_boxes;
pub mod walls;

pub use resolver::{Answer, QueryError, Resolver, ResolverConfig};
